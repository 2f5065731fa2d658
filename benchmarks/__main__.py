"""``python -m benchmarks``: :func:`benchmarks.run.main`."""

from benchmarks.run import main

raise SystemExit(main())
