"""Problem kinds defined next to their domain: ``mpc``, ``design``, ``fit``, ``critical-load``
and ``atlas``.

The contract of a problem kind
------------------------------
A kind is a module registered in :data:`tracopt.app.problems.PLUGIN_KINDS` (kind name
-> module path; imported on first use) that provides:

``SECTIONS`` : tuple of str
    The sections the file must have besides ``[output]`` (each may be empty, ``{}``);
    any other top-level key is an error.
``FORMATS`` : tuple of str
    The result formats ``[output] formats`` may choose from (default: all of them).
``parse(err, table, common) -> Problem``
    Validate the kind's sections of ``table`` (the TOML as a dict) and return a frozen
    dataclass derived from :class:`tracopt.app.problems.Problem`, built with
    ``**common`` (kind, origin, title, description, output, run). Every check goes through
    ``err``, a :class:`tracopt.app.checks.Validator` (``err.keys``, ``err.number``,
    ``err.grid``, ``err.api``, ``err.fail``, ...), and the shared sections through
    :func:`tracopt.app.checks.parse_wheel` and :func:`tracopt.app.checks.parse_soil`, so
    that every bad key or value is one :class:`tracopt.app.checks.ProblemError` naming
    the file, the section and what is allowed. Nothing is computed here.
``solve(problem, progress) -> Solved``
    Compute everything and return a :class:`tracopt.app.problems.Solved`: ``data`` (the
    API's result objects), ``inputs`` and ``results`` (JSON-ready dicts; the keys of
    ``results`` also appear at the top level of ``summary.json``), ``lines`` (the text
    summary) and ``files`` (``(name, write)`` pairs, ``write(path)`` writing one file
    whole, e.g. with :func:`tracopt.common.io.atomic_write_text`). ``solve`` writes
    nothing: :func:`tracopt.app.runner.solve` calls the writers once everything is
    computed, then ``summary.json``. ``progress`` is True, False or None (a bar on a
    terminal) and may be ignored. ``problem.run`` (:class:`tracopt.app.problems.RunOptions`,
    from ``[run]`` and the ``tracopt run`` options) holds ``workers``, ``scheduler``
    and ``chunks`` for a kind that sweeps (docs/scaling.md); others ignore it.

``work(problem) -> Work`` (optional)
    The size of the problem (:class:`tracopt.app.problems.Work`: what a point is, how
    many), checked against the file's work limit before ``solve`` is called
    (:mod:`tracopt.common.work`, docs/errors.md). Computes nothing.

A value the computation rejects is an :class:`tracopt.common.errors.InputError` (the
runner reports it as a ProblemError of the file), a failed computation a
:class:`tracopt.common.errors.SolverError`; any other exception is a bug and keeps its
traceback. The kind's schema goes in docs/problems.md, a bundled example in problems/.
"""
