"""``python -m vqe``: see vqe.app."""

from vqe.app import main

if __name__ == "__main__":
    raise SystemExit(main())
