# Table of contents of the aisac-teach book (paths relative to the repository root).
format: jb-book
root: book/intro
parts:
  - caption: Model
    chapters:
      - file: book/system_model
      - file: book/aisac_mechanism
  - caption: Reference
    chapters:
      - file: book/assumptions
