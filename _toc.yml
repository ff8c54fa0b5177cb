# Table of contents of the aisac-teach book (paths relative to the repository root).
format: jb-book
root: book/intro
parts:
  - caption: Model
    chapters:
      - file: book/system_model
      - file: book/aisac_mechanism
  - caption: Beamforming
    chapters:
      - file: book/fractional_programming
      - file: book/sdr
      - file: book/beamforming_ao
      - file: book/beamforming_gap
  - caption: Trajectories
    chapters:
      - file: book/trajectories
  - caption: Reproduction
    chapters:
      - file: book/reproduce
  - caption: Reference
    chapters:
      - file: book/assumptions
      - file: book/faults
      - file: book/instructors
      - file: book/architecture
      - file: book/bibliography
