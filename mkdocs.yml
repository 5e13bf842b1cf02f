# The documentation site: mkdocs build --strict (test/test_docs_site.py builds it).
# mkdocs-material is the Python convention (PyPI); the pages are plain Markdown under docs/.
site_name: qrl_nav
site_description: Quantum, hybrid and classical DDPG navigation for ROS 2
docs_dir: docs
site_dir: build/site
theme:
  name: material
nav:
  - Home: index.md
  - Deploying on a robot: deploy.md
  - The method: method.md
  - Training and sweeps: training.md
  - Results: results.md
  - ROS 2: ros2.md
  - Quantum hardware: hardware.md
  - Benchmarks: benchmarks.md
  - Architecture: architecture.md
  - Mutation testing: mutation.md
  - Reference:
      - qrl-nav commands: reference/cli.md
      - Node parameters: reference/parameters.md
      - Run configuration: reference/config.md
      - Topics: reference/topics.md
  - Result studies:
      - Table 1 runs: results/README.md
      - The late swing: results/swing/README.md
      - The tail-averaged actor: results/tail_decision/README.md
      - A CPU-type repeat: results/cpu_repeat/README.md
      - Arithmetic across CPUs: results/arithmetic/README.md
      - The clip study: results/clip_study/README.md
      - Hardware read-outs: results/hardware/README.md
      - Hardware read-outs, the table: results/hardware/results.md
      - Full runs, speed: results/speed_full_runs/README.md
      - Benchmark records: results/bench/README.md
# Run directories (thousands of files: logs, policies, curves) are data, not pages.
exclude_docs: |
  results/*/*/
  results/**/*.csv
  results/**/*.json
  results/**/*.pt
  results/**/*.yaml
  results/**/*.txt
  calibration/
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: info  # links to run directories: test_doc_commands checks they exist
  anchors: warn
