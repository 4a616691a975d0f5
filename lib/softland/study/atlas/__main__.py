"""``python -m softland.study.atlas``: the same as ``python -m softland.study atlas``."""

from softland.study.atlas.runner import main

main()
