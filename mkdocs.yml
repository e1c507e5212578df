site_name: jaxhair
site_description: Differentiable elastocapillary wetting of hairy surfaces in JAX
docs_dir: docs
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
  palette:
    primary: indigo
hooks:
  - docs/hooks.py
exclude_docs: |
  benchmarks/README.md
  hooks.py
  run_tutorial.py
  tutorials/*.py
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            docstring_options:
              # parameter types live in the signatures and the text ("[rad]", "(M, N)"), not
              # in Google-style "(type)" annotations
              warn_missing_types: false
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            members_order: source
            filters: ["!^_"]
            show_signature_annotations: false
            merge_init_into_class: true
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight
validation:
  links:
    not_found: warn
    anchors: warn
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - The physics: physics.md
  - Tutorials:
      - Quick start: tutorials/quickstart.md
      - Design walk-through: tutorials/design.md
      - Pressure and dynamics: tutorials/pressure_dynamics.md
  - How-to:
      - Phase maps, sweeps and points: how-to/phase-maps.md
      - Design: how-to/design.md
      - Laplace pressure: how-to/pressure.md
      - Dynamics: how-to/dynamics.md
      - Drops: how-to/drops.md
      - 3D arrays: how-to/three-d.md
      - Multi-host sweeps: how-to/multi-host.md
  - Performance:
      - Overview: performance.md
      - Benchmark results: benchmarks/RESULTS.md
      - Chains: benchmarks/CHAIN_RESULTS.md
      - Verdicts: benchmarks/VERDICTS.md
      - Extreme cases: benchmarks/EXTREMES.md
      - Exact core: benchmarks/ANALYTIC.md
      - Dynamics: benchmarks/DYNAMICS.md
      - Pressure: benchmarks/PRESSURE.md
      - Finite drops: benchmarks/DROPS.md
      - Test suite: benchmarks/TESTSUITE.md
  - Reliability: reliability.md
  - Architecture: ARCHITECTURE.md
  - API reference:
      - api/index.md
      - jaxhair.analytic: api/analytic.md
      - jaxhair.apparent: api/apparent.md
      - jaxhair.batching: api/batching.md
      - jaxhair.boundaries: api/boundaries.md
      - jaxhair.chain: api/chain.md
      - jaxhair.chain_energy: api/chain_energy.md
      - jaxhair.chain_newton: api/chain_newton.md
      - jaxhair.cli: api/cli.md
      - jaxhair.closed_forms: api/closed_forms.md
      - jaxhair.design: api/design.md
      - jaxhair.discrete: api/discrete.md
      - jaxhair.drop: api/drop.md
      - jaxhair.drop_plot: api/drop_plot.md
      - jaxhair.dynamics: api/dynamics.md
      - jaxhair.dynamics_plot: api/dynamics_plot.md
      - jaxhair.elastica: api/elastica.md
      - jaxhair.elliptic: api/elliptic.md
      - jaxhair.extrapolate: api/extrapolate.md
      - jaxhair.fast_equilibria: api/fast_equilibria.md
      - jaxhair.figures: api/figures.md
      - jaxhair.hessian: api/hessian.md
      - jaxhair.implicit: api/implicit.md
      - jaxhair.laplace: api/laplace.md
      - jaxhair.minimise: api/minimise.md
      - jaxhair.newton: api/newton.md
      - jaxhair.params: api/params.md
      - jaxhair.precision: api/precision.md
      - jaxhair.pressure: api/pressure.md
      - jaxhair.programs: api/programs.md
      - jaxhair.reproduce: api/reproduce.md
      - jaxhair.results: api/results.md
      - jaxhair.roots: api/roots.md
      - jaxhair.runtime: api/runtime.md
      - jaxhair.stability: api/stability.md
      - jaxhair.stored: api/stored.md
      - jaxhair.suspended: api/suspended.md
      - jaxhair.sweep: api/sweep.md
      - jaxhair.units: api/units.md
      - jaxhair.verdicts: api/verdicts.md
