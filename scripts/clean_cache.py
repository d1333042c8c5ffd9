"""`make clean-cache`: delete numba's cache files under the package and the generated kernel files.

The next run compiles everything afresh (a fresh clone's state).
"""

from manipctl._jit.cache import clean
from manipctl.dynamics.codegen import clear_cache

if __name__ == "__main__":
    removed = clean()
    removed_gen = clear_cache()
    print(f"removed {removed} numba cache files and {removed_gen} generated kernel files")
