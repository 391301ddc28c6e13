"""Handlers of the ``vrbench`` subcommands, one module per command group.

Each handler is ``main(args: argparse.Namespace) -> int`` and is imported only when its
command runs, so ``vrbench --help`` stays fast and imports no numba.
"""
