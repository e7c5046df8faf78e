# cython: language_level=3
"""The one explicit state of a simulation, as seen by the compiled kernels.

``State`` holds raw pointers into arrays owned by :class:`chiralgran._engine.Engine`
(numpy arrays and the neighbour list's malloc'd rows) plus the scalars of the cell, the
drive, the model and the integrator.  The kernels take it as an argument:

* ``_cell.pxd``      space: cell geometry and drive rates (pure, inline)
* ``_nlist.pyx``     the Verlet list with per-contact tangential history
* ``_forces.pyx``    pair law + one-body terms, written into a caller-given ``ForceOut``
* ``_integrate.pyx`` the velocity-Verlet loop, box flips and wrapping, observer slots

Layout: particle arrays are C-contiguous float64, (N, 2) for vectors.  The half Verlet
list stores, for every i, the neighbours j > i sorted by j, each with the index (0..8) of
its periodic image k = (kx, ky) in {-1, 0, 1}^2 so that r_ij = r_i - r_j - H k.
Positions are wrapped into the cell and the cell is reduced (box flip) only when the list
is rebuilt, so k is constant between rebuilds.
"""
from chiralgran._cell cimport CellGeom, DriveSpec
from chiralgran._friction cimport ContactParams

# error codes of the kernels
cdef enum:
    E_NONE = 0
    E_NONFINITE = 1
    E_OVERLAP = 2
    E_CELL = 3
    E_MEMORY = 4

# observer slots and region maps
cdef enum:
    MAX_SLOTS = 32
    MAX_MAPS = 8


cdef struct Particles:
    int n
    double* pos           # (n, 2)
    double* vel           # (n, 2) velocities (half-step inside a step)
    double* theta         # (n,)
    double* omega         # (n,)
    double* radius        # (n,)
    double* mass          # (n,)
    double* inv_mass      # (n,)
    double* inv_inertia   # (n,), 0 where I = 0
    unsigned char* mobile # (n,) 0 for walls (moved kinematically)
    double* x0            # (n, 2) reference positions of walls (undeformed frame)
    double* ext_force     # (n, 2) constant loads
    double* ext_torque    # (n,)
    int use_ext
    int use_walls
    double rmax           # largest radius


cdef struct Model:
    ContactParams cp
    double zeta           # translational substrate drag
    double zeta_r         # rotational substrate drag
    int rdrag_flow        # rotational drag relative to the streaming rotation rate


cdef struct NList:
    int n
    int* start            # (n + 1) row starts
    int* nbr              # (cap,) j of each pair
    unsigned char* img    # (cap,) image index of each pair
    double* hist          # (cap,) tangential spring s of each pair
    unsigned char* state  # (cap,) 0 new/open, 1 sticking, 2 sliding +, 3 sliding -
    double* pfn           # (cap,) fn, ft of each pair at the last recorded step
    double* pft           #   (observer buffers, written only when obs.record_pairs)
    int cap
    int npairs
    double skin
    double* pos_build     # (n, 2) positions at the last build
    double Hb[4]          # cell at the last build
    long long nbuilds
    int valid


cdef struct Integrator:
    double dt
    double t
    long long step_count
    int second_order      # verlet-predicted scheme
    double overlap_limit  # stop when an overlap exceeds this x the smaller radius
    int rebuild_every     # force a rebuild every k steps (0: skin criterion only)
    int nt                # OpenMP threads
    double* fb            # (nt, n, 3) interaction force/torque thread buffers; [0] = total
    double* ob            # (n, 3) one-body forces/torques (drag, SLLOD force, loads)
    double* sb            # (nt, 8) stress/energy thread buffers
    int have_onebody
    double err[4]         # last overlap error: flag, i, j, overlap
    double* vpred         # (n, 2) predicted full-step velocities (verlet-predicted)
    double* wpred         # (n,)


cdef struct Slot:
    # one observer's accumulators: time integral of the IK stress sigma = -raw / area
    int active
    int map               # region map (-1: cell only)
    double acc[4]         # integral of raw / area dt (xx, xy, yx, yy); sigma = -acc / time
    double acc_raw[4]     # integral of raw dt (exact form when the area is constant)
    double amin           # smallest and largest cell area seen
    double amax
    double time
    double* acc_region    # (2, nregion of the map, 4): integrals of region raw / area dt
                          # and of region raw dt


cdef struct Observers:
    int nslots            # slots in use (active or not) = highest id + 1
    Slot slots[MAX_SLOTS]
    int nmaps
    int* maps[MAX_MAPS]   # (n,) region of each particle (-1: none)
    int nregion[MAX_MAPS]
    int mapoff[MAX_MAPS]  # first row of each map in the region stress buffer
    int nreg_total
    double* rb            # (nt, max(1, nreg_total), 4) region stress thread buffers
    int record_pairs      # store each step's pair forces in nl.pfn / nl.pft


cdef struct State:
    CellGeom cell
    DriveSpec drive
    Particles p
    Model m
    NList nl
    Integrator ig
    Observers obs
