"""``python -m softland.study <command>``: :func:`softland.study.cli.main`."""

from softland.study.cli import main

main()
