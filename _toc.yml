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
      - file: book/trajectory_search
  - caption: Reproduction
    chapters:
      - file: book/reproduce
      - file: book/claims_over_drops
  - caption: Reference
    chapters:
      - file: book/assumptions
      - file: book/faults
      - file: book/instructors
      - file: book/architecture
      - file: book/api
        sections:
          - file: book/api/package
          - file: book/api/params
          - file: book/api/geometry
          - file: book/api/channels
          - file: book/api/metrics
          - file: book/api/schedules
          - file: book/api/errors
          - file: book/api/beamforming
          - file: book/api/trajectory
          - file: book/api/plotting
          - file: book/api/explore
          - file: book/api/drawing
      - file: book/bibliography
