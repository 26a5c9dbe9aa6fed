site_name: rubsweep
site_description: Regime maps, branches and diagnosis of rotor/stator rub (Jeffcott rub model)
docs_dir: docs
strict: true
theme:
  name: material
  features: [navigation.sections, content.code.copy]
nav:
  - Home: index.md
  - Guide:
      - The model: model.md
      - Classification: classification.md
      - Theory and boundaries: theory.md
      - Transients: transients.md
      - Branches: branches.md
      - Identification: identification.md
      - Diagnosis: diagnosis.md
      - Discovery: discovery.md
      - Rig files: rig-files.md
      - Speed: speed.md
      - Clusters: clusters.md
      - Reliability: reliability.md
      - How we know: how-we-know.md
  - API reference: api.md
  - Code:
      - Layout: layout.md
      - Architecture: ARCHITECTURE.md
      - Interfaces: interfaces.md
validation:
  omitted_files: warn
  absolute_links: warn
  links:
    anchors: warn
    unrecognized_links: warn
markdown_extensions:
  - tables
  - admonition
  - toc:
      permalink: true
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: numpy
            show_signature_annotations: true
