# The documentation as a site: `pip install mkdocs && mkdocs build --strict` (or `mkdocs serve`).
# mkdocs is not a dependency of the project; tests/test_docs.py checks this nav against docs/.
site_name: counterbalance
site_description: ZMP-based balance of walking humanoids in MuJoCo (ZMP Jacobian Counterbalance, Bachar 2004)
docs_dir: docs
theme:
  name: mkdocs
validation:  # mkdocs >= 1.6: with --strict, a link to a missing page or heading fails the build
  links:
    anchors: warn
markdown_extensions:
  - toc:
      permalink: true
  - tables
  - fenced_code
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Concepts:
      - The yardstick: concepts/yardstick.md
      - The run specification: concepts/run-spec.md
      - The two engines: concepts/engines.md
      - The counterbalance loop: concepts/counterbalance.md
      - The optimize corrector: concepts/optimize.md
      - Robots and motors: concepts/robots.md
      - Motion files: concepts/motions.md
  - How-to:
      - Use the browser view: how-to/use-the-view.md
      - Use the HTTP API: how-to/use-the-api.md
      - Make a walk: how-to/make-a-walk.md
      - Run sweeps: how-to/run-sweeps.md
      - Run a sweep on a Ray cluster: how-to/ray-cluster.md
      - Add a robot: how-to/add-a-robot.md
      - Add a measure: how-to/add-a-measure.md
  - Reference:
      - Command line: reference/cli.md
      - HTTP API: reference/http.md
  - Architecture: architecture.md
  - Results:
      - Results: results.md
      - Robustness: robustness.md
      - Performance: performance.md
      - Playback as Webots plays it: webots.md
