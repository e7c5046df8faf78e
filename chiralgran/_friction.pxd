# cython: language_level=3
"""The contact law of chiralgran, in one place (see docs/model.md, "Contact law").

Everything here is ``cdef inline ... noexcept nogil`` and is compiled into the engine
(`_engine.pyx`).  One call evaluates one contact between discs i and j.

Conventions (2D, z out of the plane, counterclockwise positive):
  n   = r_ij / |r_ij|,  r_ij = r_i - r_j (minimum image)          points from j to i
  t   = z x n = (-n_y, n_x)                                       tangent
  a_i = R_i d / (R_i + R_j)                                       lever arm of i (SM torque)
  v_c = v_i - v_j - (a_i w_i + a_j w_j) t                         contact-point velocity of i rel. j
  vn  = v_c . n,  vt = v_c . t
  f   = fn n + ft t   (force on i;  j receives -f)
  fn  = kn delta - zeta_n vn
  ft  = -kt s - zeta_t vt, truncated to |ft| <= mu_eff |fn|
  tau_i = -a_i ft,  tau_j = -a_j ft
  mu_eff = mu (1 + eps * sense), with the sense from one of three rules (``sense_rule``):
    SENSE_FORCE (default): sense = sign(ft_trial): +1 when the trial force on i points
           along +t, i.e. resists i's contact point sliding clockwise around j (vt < 0,
           (v_c x r_ij).z > 0 when it slides), -1 for the other sense;
    SENSE_VELOCITY: sense = +1 if vt < 0, -1 if vt > 0 (the SM's sign of
           (v_c x r_ij).z), ties (vt == 0) broken by the trial force;
    SENSE_CENTRE_VELOCITY: the same with the centre velocities only, vtc = (v_i - v_j).t.
  truncation (``trunc``): TRUNC_TOTAL (default) caps the whole -kt s - zeta_t vt;
    TRUNC_SPRING caps the spring -kt s alone and adds the dashpot after (the force rule
    then takes the sense of the spring force).
The scalar s is the tangential spring in the co-rotating contact frame (s_vec = s t), so it
stays in the tangent line as the contact rotates, exactly as the SM's projected update.
"""

cdef enum:
    SENSE_FORCE = 0
    SENSE_VELOCITY = 1
    SENSE_CENTRE_VELOCITY = 2

cdef enum:
    TRUNC_TOTAL = 0
    TRUNC_SPRING = 1


cdef struct ContactParams:
    double kn
    double kt
    double zeta_n
    double zeta_t
    double mu
    double eps
    int friction      # 0: frictionless (no tangential force, no torque, no history)
    int sense_rule    # SENSE_FORCE, SENSE_VELOCITY, SENSE_CENTRE_VELOCITY
    int trunc         # TRUNC_TOTAL, TRUNC_SPRING


cdef struct ContactOut:
    double fn         # normal force component along n (on i)
    double ft         # tangential force component along t (on i)
    double s_new      # tangential spring after the Coulomb truncation
    int sliding       # 0 sticking, +1 sliding with sense +1 (mu(1+eps)), -1 sense -1


cdef inline double _sign(double x) noexcept nogil:
    return 1.0 if x > 0.0 else (-1.0 if x < 0.0 else 0.0)


cdef inline void contact_law_default(const ContactParams* p, double delta, double vn, double vt,
                                     double s_trial, ContactOut* out) noexcept nogil:
    """``contact_law`` for the default variant (SENSE_FORCE, TRUNC_TOTAL), without the
    variant dispatch: the pair loop calls it when the model uses the defaults."""
    cdef double fn = p.kn * delta - p.zeta_n * vn
    cdef double ft, fcrit, sense, afn
    out.fn = fn
    if p.friction == 0:
        out.ft = 0.0
        out.s_new = 0.0
        out.sliding = 0
        return
    ft = -p.kt * s_trial - p.zeta_t * vt
    sense = _sign(ft)
    afn = fn if fn >= 0.0 else -fn
    fcrit = p.mu * (1.0 + p.eps * sense) * afn
    if ft > fcrit or ft < -fcrit:
        ft = fcrit if ft > 0.0 else -fcrit
        out.sliding = <int> sense if sense != 0.0 else 1
        if p.kt > 0.0:
            out.s_new = -(ft + p.zeta_t * vt) / p.kt
        else:
            out.s_new = 0.0
    else:
        out.sliding = 0
        out.s_new = s_trial
    out.ft = ft


cdef inline double _sense(const ContactParams* p, double f, double vt, double vtc) noexcept nogil:
    """Chiral sense of the sliding threshold for trial force f (see the module docstring)."""
    cdef double v
    if p.sense_rule == SENSE_FORCE:
        return _sign(f)
    v = vt if p.sense_rule == SENSE_VELOCITY else vtc
    if v < 0.0:
        return 1.0
    elif v > 0.0:
        return -1.0
    return _sign(f)


cdef inline void contact_law(const ContactParams* p, double delta, double vn, double vt,
                             double vtc, double s_trial, ContactOut* out) noexcept nogil:
    """Normal spring-dashpot plus chiral Coulomb friction for one contact.

    delta : overlap (> 0);  vn, vt : contact-point relative velocity components;
    vtc : tangential component of the centre relative velocity (SENSE_CENTRE_VELOCITY only);
    s_trial : tangential spring before truncation (already incremented by the integrator).
    """
    cdef double fn = p.kn * delta - p.zeta_n * vn
    cdef double ft, fcrit, sense, afn, fs
    out.fn = fn
    if p.friction == 0:
        out.ft = 0.0
        out.s_new = 0.0
        out.sliding = 0
        return
    afn = fn if fn >= 0.0 else -fn
    if p.trunc == TRUNC_SPRING:
        fs = -p.kt * s_trial
        sense = _sense(p, fs, vt, vtc)
        fcrit = p.mu * (1.0 + p.eps * sense) * afn
        if fs > fcrit or fs < -fcrit:
            fs = fcrit if fs > 0.0 else -fcrit
            out.sliding = <int> sense if sense != 0.0 else 1
            out.s_new = -fs / p.kt if p.kt > 0.0 else 0.0
        else:
            out.sliding = 0
            out.s_new = s_trial
        out.ft = fs - p.zeta_t * vt
        return
    ft = -p.kt * s_trial - p.zeta_t * vt
    # sliding sense = the direction the contact would slide, i.e. against the trial force
    # ("the sliding threshold depends on the direction of the force", main text).  For a
    # contact that slides this is sign((v_c x r_ij).z) of the SM; unlike the velocity it
    # never caps a force that points along the slip velocity (docs/validation.md).
    sense = _sense(p, ft, vt, vtc)
    fcrit = p.mu * (1.0 + p.eps * sense) * afn
    if ft > fcrit or ft < -fcrit:
        ft = fcrit if ft > 0.0 else -fcrit
        out.sliding = <int> sense if sense != 0.0 else 1
        if p.kt > 0.0:
            out.s_new = -(ft + p.zeta_t * vt) / p.kt
        else:
            out.s_new = 0.0
    else:
        out.sliding = 0
        out.s_new = s_trial
    out.ft = ft
