# The documentation site: `mkdocs serve` to read it while writing, `mkdocs build --strict` to
# build it (a broken link or a page missing from the navigation fails the build).
site_name: formation-sitl
site_description: >-
  A MAVLink software-in-the-loop ground station for leader-oriented formation flight of
  quad-rotors.
docs_dir: docs
site_dir: build/site
use_directory_urls: false
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight
  palette:
    scheme: default
    primary: indigo

extra_css:
  - extra.css

markdown_extensions:
  - tables
  - toc:
      permalink: true
  - admonition
  - pymdownx.highlight
  - pymdownx.superfences

validation:
  nav:
    omitted_files: warn
    not_found: warn
  links:
    not_found: warn
    anchors: warn
    unrecognized_links: warn

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Missions:
      - Writing a mission: writing-a-mission.md
      - Mission reference: mission-reference.md
  - How it flies:
      - The controller: controller.md
      - Clocks and timing: timing.md
      - The link: link.md
      - Safety: safety.md
      - The simulated world: world.md
  - Using it:
      - Real autopilots: autopilots.md
      - Campaigns: campaigns.md
      - Live view and animation: live-view.md
      - The record: record.md
      - Commands: commands.md
      - Python API and pytest plugin: python-api.md
  - Performance: performance.md
  - Inside:
      - Architecture: architecture.md
      - Custom laws: custom_law.md
