"""The loops and their one entry point: :func:`closed_loop` (every loop kind) and
:func:`simulate` (every loop, one options table, the fast path chosen by what the loop is).
"""
