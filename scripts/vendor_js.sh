#!/usr/bin/env bash
# Vendor the JavaScript the rendered book needs, so that its pages work offline:
# RequireJS and the ipywidgets HTML manager (widgets embedded in the pages) and
# MathJax 3 (math). Each package is fetched once with `npm pack` at an exact
# version, checked against its registry integrity hash, kept in _vendor/cache/ and
# unpacked into _vendor/static/aisac-vendor/, which _config.yml lists in
# html_static_path (so the files land in _build/html/_static/aisac-vendor/) and in
# exclude_patterns. _vendor/ is git-ignored. Idempotent: a second run with the same
# versions does nothing.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
vendor=$root/_vendor
cache=$vendor/cache
out=$vendor/static/aisac-vendor

# name@version and the npm registry's sha512 integrity of its tarball.
# html-manager 1.0.x is the one ipywidgets 8.1 embeds (ipywidgets.embed: ^1.0.1).
packages=(
  "requirejs@2.3.7 sha512-DouTG8T1WanGok6Qjg2SXuCMzszOo0eHeH9hDZ5Y4x8Je+9JB38HdTLT4/VA8OaUhBa0JPVHJ0pyBkM1z+pDsw=="
  "@jupyter-widgets/html-manager@1.0.15 sha512-5thBIV6ymNgmPVOHvzx+gGy8ZSKmSazhtGw4/c4xJDVzRhG9PTeQsRjF3FUTopvFi//SABeNz1yp47bCrJ3CQA=="
  "mathjax@3.2.2 sha512-Bt+SSVU8eBG27zChVewOicYs7Xsdt40qm4+UpHyX7k0/O9NliPc+x77k1/FEsPsjKPZGJvtRZM1vO+geW0OhGw=="
)
stamp_want=$(printf '%s\n' "${packages[@]}" | sha256sum | cut -d' ' -f1)
if [[ -f $out/.stamp && $(cat "$out/.stamp") == "$stamp_want" ]]; then
  echo "vendored JS up to date: $out"
  exit 0
fi

mkdir -p "$cache"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
for entry in "${packages[@]}"; do
  spec=${entry%% *}
  want=${entry#* }
  tgz=$cache/$(echo "$spec" | sed 's/^@//; s#/#-#; s/@/-/').tgz
  if [[ ! -f $tgz ]]; then
    echo "== npm pack $spec"
    (cd "$tmp" && npm pack --silent "$spec" >/dev/null)
    mv "$tmp"/*.tgz "$tgz"
  fi
  got="sha512-$(openssl dgst -sha512 -binary "$tgz" | base64 -w0)"
  if [[ $got != "$want" ]]; then
    echo "integrity mismatch for $spec: got $got, want $want" >&2
    rm -f "$tgz"
    exit 1
  fi
  name=${spec%@*}
  mkdir -p "$tmp/x/$name"
  tar xzf "$tgz" -C "$tmp/x/$name" --strip-components=1
done

x=$tmp/x
new=$tmp/aisac-vendor
mkdir -p "$new/html-manager" "$new/mathjax"
# RequireJS: the AMD loader the widget manager registers itself with.
cp "$x/requirejs/require.js" "$new/require.js"
# The widget manager bundle (AMD build, includes @jupyter-widgets/base, controls
# and output) and the font files its CSS refers to by relative path.
cp "$x/@jupyter-widgets/html-manager/dist/embed-amd.js" "$new/html-manager/"
find "$x/@jupyter-widgets/html-manager/dist" -maxdepth 1 \
  \( -name '*.woff' -o -name '*.woff2' -o -name '*.ttf' -o -name '*.eot' -o -name '*.svg' \) \
  -exec cp {} "$new/html-manager/" \;
# MathJax 3: the combined TeX+MathML+CHTML component that Sphinx loads by default,
# plus what it loads lazily from its own folder (TeX extensions, CHTML fonts, the
# menu's accessibility and speech components).
mj=$x/mathjax
cp "$mj/es5/tex-mml-chtml.js" "$mj/LICENSE" "$new/mathjax/"
for d in input output a11y sre ui adaptors; do cp -r "$mj/es5/$d" "$new/mathjax/"; done
printf '%s\n' "${packages[@]%% *}" > "$new/VERSIONS"
echo "$stamp_want" > "$new/.stamp"

rm -rf "$out"
mkdir -p "$(dirname "$out")"
mv "$new" "$out"
echo "vendored JS into $out: $(tr '\n' ' ' < "$out/VERSIONS")"
