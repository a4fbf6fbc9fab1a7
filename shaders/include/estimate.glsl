// The a posteriori error estimate of one ray, from the samples it takes
// (derivation in src/estimate.rs and docs/design.md, "Refinement"). With
// CAST_COLOUR = 1 the intensity quantities are a colour table's three
// components (they share sigma, so the transmittance terms are shared).

#if CAST_COLOUR == 1
#define EST_TAU vec3
#define EST_LARGEST(v) max(max((v).x, (v).y), (v).z)
#else
#define EST_TAU float
#define EST_LARGEST(v) (v)
#endif

// mirrors: estimate::Taken
struct Taken {
    float m;
    float h;
    EST_TAU tau;
    float sigma;
    float w;
    float t_in;
    EST_TAU i_out;
    float prior;
};

// mirrors: estimate::Estimate
struct Estimate {
    Taken s0;
    Taken s1;
    uint run;
    EST_TAU local;
    float rel;
    EST_TAU rel_i;
    EST_TAU pending_e;
    float pending_rel;
    EST_TAU pending_rel_i;
    float unseen;
    EST_TAU doubt;
    float doubt_rel;
    EST_TAU doubt_rel_i;
};

Estimate estimate_new() {
    Taken z = Taken(0.0, 0.0, EST_TAU(0.0), 0.0, 0.0, 0.0, EST_TAU(0.0), 0.0);
    return Estimate(z, z, 0u, EST_TAU(0.0), 0.0, EST_TAU(0.0), EST_TAU(0.0), 0.0, EST_TAU(0.0), 0.0, EST_TAU(0.0), 0.0,
                    EST_TAU(0.0));
}

// Newton's divided differences of the quadratic through three points:
// returns (f01, 2 f012), from which the first derivative at `at` is
// f01 + f012 (2 at - x0 - x1).
// mirrors: estimate::quadratic_derivatives  (the tau and sigma pair at once)
void quadratic_derivatives(vec3 x, EST_TAU t0, EST_TAU t1, EST_TAU t2, vec3 s, out EST_TAU t01, out EST_TAU t012,
                           out float s01, out float s012) {
    t01 = (t1 - t0) / (x.y - x.x);
    EST_TAU t12 = (t2 - t1) / (x.z - x.y);
    t012 = (t12 - t01) / (x.z - x.x);
    s01 = (s.y - s.x) / (x.y - x.x);
    float s12 = (s.z - s.y) / (x.z - x.y);
    s012 = (s12 - s01) / (x.z - x.x);
}

// The terms (e, d, d I) of subinterval `p` from the quadratic of three
// samples at x (its divided differences).
// mirrors: estimate::local_terms
void local_terms(Taken p, vec3 x, EST_TAU t01, EST_TAU t012, float s01, float s012, out EST_TAU e, out float rel,
                 out EST_TAU rel_i) {
    float lever = 2.0 * p.m - x.x - x.y;
    EST_TAU t1 = t01 + t012 * lever;
    float s1 = s01 + s012 * lever;
    float k = p.h * p.h * p.h / 24.0;
    e = p.t_in * k * (2.0 * t012 - 2.0 * p.sigma * t1 + 2.0 * p.tau * s1 - p.tau * (2.0 * s012) * p.w);
    rel = -k * 2.0 * s012;
    rel_i = rel * p.i_out;
}

// mirrors: estimate::Estimate::push  (as estimate_push)
void estimate_push(inout Estimate est, Taken s) {
    if (est.run >= 2u) {
        vec3 x = vec3(est.s0.m, est.s1.m, s.m);
        EST_TAU t01, t012;
        float s01, s012;
        quadratic_derivatives(x, est.s0.tau, est.s1.tau, s.tau, vec3(est.s0.sigma, est.s1.sigma, s.sigma), t01, t012,
                              s01, s012);
        EST_TAU e, ri;
        float r;
        if (est.run == 2u) {
            // The run's first subinterval: this quadratic is the only one
            // through it.
            local_terms(est.s0, x, t01, t012, s01, s012, e, r, ri);
            est.local += e;
            est.rel += r;
            est.rel_i += ri;
        }
        local_terms(est.s1, x, t01, t012, s01, s012, e, r, ri);
        if (est.run >= 3u) {
            // The previous quadratic's terms for the same subinterval: their
            // difference is the estimate's doubt.
            est.doubt += abs(e - est.pending_e);
            est.doubt_rel += abs(r - est.pending_rel);
            est.doubt_rel_i += abs(r - est.pending_rel) * est.s1.i_out;
        }
        est.local += e;
        est.rel += r;
        est.rel_i += ri;
        local_terms(s, x, t01, t012, s01, s012, est.pending_e, est.pending_rel, est.pending_rel_i);
    }
    est.s0 = est.s1;
    est.s1 = s;
    est.run = min(est.run + 1u, 3u);
}

// mirrors: estimate::Estimate::end_run  (as estimate_end_run)
void estimate_end_run(inout Estimate est) {
    if (est.run == 1u) {
        est.unseen += est.s1.prior;
    } else if (est.run == 2u) {
        est.unseen += est.s0.prior + est.s1.prior;
    } else if (est.run >= 3u) {
        est.local += est.pending_e;
        est.rel += est.pending_rel;
        est.rel_i += est.pending_rel_i;
    }
    est.run = 0u;
}

// The magnitude of the signed estimate plus its doubt (the largest
// component's for a colour table) for the final intensity.
// mirrors: estimate::Estimate::signed  (its magnitude, with doubt)
float estimate_signed(Estimate est, EST_TAU i_final) {
    EST_TAU v = abs(est.local + i_final * est.rel - est.rel_i) +
                max(est.doubt + i_final * est.doubt_rel - est.doubt_rel_i, EST_TAU(0.0));
    return EST_LARGEST(v);
}
