"""The ``tentacle`` command line: ``check``, ``schema``, ``kin``, ``plan``, ``bench`` and
``show``.
"""
