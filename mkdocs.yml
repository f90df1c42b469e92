site_name: tstbi_ros
site_description: Online train-slab track-bridge interaction under earthquake, on ROS 2 Jazzy
docs_dir: docs
site_dir: build/site
strict: true
nav:
  - Overview: index.md
  - Nodes and interfaces: nodes.md
  - Safety: safety.md
  - Decision quality: decision-quality.md
  - Random vibration (PEM): pem.md
  - The TSTBI model: model.md
  - Ground-motion input: ground-motion.md
  - Bags and replay: bags.md
  - Dispatch integration: dispatch.md
  - A whole line: line.md
  - Performance: performance.md
  - Development: development.md
  - References: references.md
