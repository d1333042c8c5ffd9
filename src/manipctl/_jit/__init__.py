"""Private numba plumbing of the compiled hot path (nothing here is public API).

* :mod:`manipctl._jit.cache`: on-disk cache keys that follow the source of every hot-path module, and
  the cross-process compile lock;
* :mod:`manipctl._jit.intrinsics`: array views without a reference-counted owner, data pointers;
* :mod:`manipctl._jit.options`: the compile options of every hot-path kernel;
* :mod:`manipctl._jit.simd`: the vector width, set by one explicit call at start-up
  (:func:`manipctl.configure_simd`), never on import;
* :mod:`manipctl._jit.threads`: parallel loops over ``nogil`` kernels on Python threads.

Importing this package imports none of them (and so neither numba nor llvmlite).
"""
