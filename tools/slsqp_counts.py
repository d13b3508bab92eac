"""Function-evaluation counts of scipy's SLSQP (finite-difference gradients)
on the Hock–Schittkowski problems of tests/hock_schittkowski.rs, for the
comparison table in the notes. Not part of CI (needs scipy)."""
import numpy as np
from scipy.optimize import minimize

INF = np.inf
P = {
 "HS001": (lambda x: 100*(x[1]-x[0]**2)**2+(1-x[0])**2, [], [], [(None,None),(-1.5,None)], [-2,1], 0.0),
 "HS006": (lambda x: (1-x[0])**2, [], [lambda x: 10*(x[1]-x[0]**2)], [(None,None)]*2, [-1.2,1], 0.0),
 "HS007": (lambda x: np.log(1+x[0]**2)-x[1], [], [lambda x: (1+x[0]**2)**2+x[1]**2-4], [(None,None)]*2, [2,2], -np.sqrt(3)),
 "HS010": (lambda x: x[0]-x[1], [lambda x: -3*x[0]**2+2*x[0]*x[1]-x[1]**2+1], [], [(None,None)]*2, [-10,10], -1.0),
 "HS011": (lambda x: (x[0]-5)**2+x[1]**2-25, [lambda x: -x[0]**2+x[1]], [], [(None,None)]*2, [4.9,0.1], -8.498464223),
 "HS012": (lambda x: 0.5*x[0]**2+x[1]**2-x[0]*x[1]-7*x[0]-7*x[1], [lambda x: 25-4*x[0]**2-x[1]**2], [], [(None,None)]*2, [0,0], -30.0),
 "HS021": (lambda x: 0.01*x[0]**2+x[1]**2-100, [lambda x: 10*x[0]-x[1]-10], [], [(2,50),(-50,50)], [-1,-1], -99.96),
 "HS028": (lambda x: (x[0]+x[1])**2+(x[1]+x[2])**2, [], [lambda x: x[0]+2*x[1]+3*x[2]-1], [(None,None)]*3, [-4,1,1], 0.0),
 "HS035": (lambda x: 9-8*x[0]-6*x[1]-4*x[2]+2*x[0]**2+2*x[1]**2+x[2]**2+2*x[0]*x[1]+2*x[0]*x[2], [lambda x: 3-x[0]-x[1]-2*x[2]], [], [(0,None)]*3, [0.5]*3, 1/9),
 "HS038": (lambda x: 100*(x[1]-x[0]**2)**2+(1-x[0])**2+90*(x[3]-x[2]**2)**2+(1-x[2])**2+10.1*((x[1]-1)**2+(x[3]-1)**2)+19.8*(x[1]-1)*(x[3]-1), [], [], [(-10,10)]*4, [-3,-1,-3,-1], 0.0),
 "HS043": (lambda x: x[0]**2+x[1]**2+2*x[2]**2+x[3]**2-5*x[0]-5*x[1]-21*x[2]+7*x[3],
           [lambda x: 8-x[0]**2-x[1]**2-x[2]**2-x[3]**2-x[0]+x[1]-x[2]+x[3],
            lambda x: 10-x[0]**2-2*x[1]**2-x[2]**2-2*x[3]**2+x[0]+x[3],
            lambda x: 5-2*x[0]**2-x[1]**2-x[2]**2-2*x[0]+x[1]+x[3]], [], [(None,None)]*4, [0]*4, -44.0),
 "HS044": (lambda x: x[0]-x[1]-x[2]-x[0]*x[2]+x[0]*x[3]+x[1]*x[2]-x[1]*x[3],
           [lambda x: 8-x[0]-2*x[1], lambda x: 12-4*x[0]-x[1], lambda x: 12-3*x[0]-4*x[1],
            lambda x: 8-2*x[2]-x[3], lambda x: 8-x[2]-2*x[3], lambda x: 5-x[2]-x[3]], [], [(0,None)]*4, [0]*4, -15.0),
 "HS048": (lambda x: (x[0]-1)**2+(x[1]-x[2])**2+(x[3]-x[4])**2, [],
           [lambda x: x[0]+x[1]+x[2]+x[3]+x[4]-5, lambda x: x[2]-2*(x[3]+x[4])+3], [(None,None)]*5, [3,5,-3,2,-2], 0.0),
 "HS071": (lambda x: x[0]*x[3]*(x[0]+x[1]+x[2])+x[2], [lambda x: x[0]*x[1]*x[2]*x[3]-25], [lambda x: sum(v*v for v in x)-40], [(1,5)]*4, [1,5,5,1], 17.0140173),
 "HS076": (lambda x: x[0]**2+0.5*x[1]**2+x[2]**2+0.5*x[3]**2-x[0]*x[2]+x[2]*x[3]-x[0]-3*x[1]+x[2]-x[3],
           [lambda x: 5-x[0]-2*x[1]-x[2]-x[3], lambda x: 4-3*x[0]-x[1]-2*x[2]+x[3], lambda x: x[1]+4*x[2]-1.5], [], [(0,None)]*4, [0.5]*4, -4.681818181),
}
for name, (f, ineq, eq, bounds, x0, fstar) in P.items():
    cons = [{"type": "ineq", "fun": c} for c in ineq] + [{"type": "eq", "fun": c} for c in eq]
    calls = {"f": 0}
    def fc(x, f=f):
        calls["f"] += 1
        return f(x)
    r = minimize(fc, np.array(x0, float), method="SLSQP", bounds=bounds, constraints=cons,
                 options={"ftol": 1e-10, "maxiter": 500})
    ok = abs(r.fun - fstar) <= 1e-6 * max(1, abs(fstar))
    print(f"{name} nfev={r.nfev} objective_calls={calls['f']} nit={r.nit} f={r.fun:.9f} ok={ok}")
