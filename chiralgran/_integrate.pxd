# cython: language_level=3
"""The integrator: velocity Verlet with Lees-Edwards cells, SLLOD and walls (declarations)."""
from chiralgran._state cimport State

cdef int rebuild(State* st, int stepping) noexcept nogil
cdef int initial_forces(State* st) noexcept nogil
cdef int verlet_run(State* st, long long nsteps, long long* done, double* errbuf) noexcept nogil
cdef void slots_accumulate(State* st, const double* stress, const double* rb,
                           double dt) noexcept nogil
