# Sourced by scripts/test and scripts/book: make ./.venv hold the pinned
# requirements and the package (editable), reinstalling only when
# requirements.txt or pyproject.toml changed.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
venv=${AISAC_VENV:-$root/.venv}
python=${PYTHON:-python3}
stamp=$venv/.aisac-installed
want=$(cat "$root/requirements.txt" "$root/pyproject.toml" | sha256sum | cut -d' ' -f1)
if [[ ! -x $venv/bin/python || ! -f $stamp || $(cat "$stamp") != "$want" ]]; then
  echo "== setting up $venv (first run takes a few minutes)"
  "$python" -m venv "$venv"
  "$venv/bin/python" -m pip install -q --upgrade pip
  "$venv/bin/python" -m pip install -q -r "$root/requirements.txt"
  "$venv/bin/python" -m pip install -q --no-deps -e "$root"
  "$venv/bin/python" -m ipykernel install --prefix "$venv" --name python3 >/dev/null
  echo "$want" > "$stamp"
fi
export PATH=$venv/bin:$PATH
# Notebooks and tests must not pick up a display or per-user matplotlib settings.
export MPLBACKEND=Agg
cd "$root"
