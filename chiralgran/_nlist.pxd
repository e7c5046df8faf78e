# cython: language_level=3
"""The Verlet list with per-contact tangential history (declarations; see _nlist.pyx)."""
from chiralgran._cell cimport CellGeom
from chiralgran._state cimport NList, Particles

cdef int nlist_init(NList* nl, int n) noexcept nogil
cdef void nlist_free(NList* nl) noexcept nogil
cdef int nlist_reserve(NList* nl, int cap) noexcept nogil
cdef int nlist_build(NList* nl, const CellGeom* c, const Particles* p) noexcept nogil
cdef void nlist_mark_built(NList* nl, const CellGeom* c, const Particles* p) noexcept nogil
cdef void nlist_affine_since_build(const NList* nl, const CellGeom* c, double* T) noexcept nogil
cdef bint nlist_skin_violated(const NList* nl, const double* T, double dmax2,
                              double rmax) noexcept nogil
cdef bint nlist_needs_rebuild(const NList* nl, const CellGeom* c, const Particles* p,
                              double rrefx, double rrefy) noexcept nogil
cdef double nlist_cutoff(const NList* nl, const Particles* p) noexcept nogil
