"""empc — explicit model predictive control for Python.

The pipeline: a YAML problem (:mod:`empc_cli.loader`) becomes a typed
:class:`~empc_cli.problem.Problem`, is condensed (:mod:`empc_cli.compile`) into
a canonical :class:`~empc_cli.program.MPQP`, solved by a backend plugin into a
:class:`~empc_cli.partition.Partition`, exported by an exporter plugin and
checked by ``empc verify`` against an online solver plugin.
"""

__version__ = "0.1.0"
