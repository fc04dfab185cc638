"""What the paper prints, and the reconciled audit of it: plain data, importing nothing.

The paper: "Compensation Function Observer-based Backstepping Sliding Mode Control of
Uncertain Electro-Hydraulic Servo Systems" (text extraction
``/work/shared/paper/000_c8cdeef700e00177.txt``; line numbers below refer to it).

:data:`PRINTED`
    The printed expressions and numbers, keyed by place (``"eq (N): what"``,
    ``"Section 4: what"``, ``"Table 2: row"``), written as the paper shows them:
    sympy-parsable strings, numbers, or lists/dicts of them. Nothing here is
    corrected; :mod:`ehss_design.studies.audit` compares these entries with what the
    toolkit derives or measures. Symbol names in the strings:

    * plant (eqs 1-7): ``m, A, B, beta_e, V_t, C_t, k_t, P_s, P_L, u, f_d`` (as in
      :mod:`ehss_design.model.symbolic`), ``x_p, dx_p, ddx_p`` (piston position and its
      derivatives), ``dP_L``, ``Q_L``, ``df_d`` (the rate of ``f_d``), ``phi``, ``R_1``,
      ``R_2``, ``F``, ``Delta_R1``, ``Delta_R2``, ``f_k``, ``f_u``, ``x1..x3``;
    * observer (eqs 8-22): ``z1..z4``, ``L_e`` (the product ``L e_c``), ``e_c1..e_c4``,
      ``A_c, E_c, B`` (the matrices of eqs 13-14), ``fhat_u``, ``df_u`` (the rate of
      ``f_u``), gains ``l1, l2, l3, lam`` (lambda), ``le1..le4``, ``s``, ``omega``;
    * control (eqs 23-45): ``e1, e2, e3, S, x_d, dx_d, ddx_d, dddx_d, ddddx_d`` (the
      printed four-dot derivative), ``x_2d, x_3d, dx_2d, dx_3d, X_d, x_4, xhat_4, e_c4``,
      ``V1, V2, V3, V3_0, alpha0, t``, gains ``k1, k2, k3, c1, c2``;
    * indices (eqs 46-48): ``e`` (indexed, ``e[i]`` = e1(i)), ``i, N, T_s, E_MAE``.

:data:`AUDIT`
    The 132 items of the reconciled line-by-line audit (``/work/audit/reconciled.json``;
    the resolutions are explained in ``/work/audit/reconciled.md``), as the reviewers
    wrote them: ``id, item, equations, place, location`` (line numbers), ``printed``
    (the reviewers' rendering), ``kind`` (agrees, error, slip, conservative,
    extraction, remark, unchecked), ``check`` (symbolic, numeric, simulation,
    reading), ``note``, ``found_by``; ``reading`` (what the text should read) for
    items checked by reading; ``decides`` (what would decide it) for ``extraction``
    items; ``why`` (why it cannot be checked) for ``unchecked`` items.

:data:`NUMBERS`
    Every number printed in the Abstract, Section 4 (text, Table 1 and Table 2) and
    the Conclusions: ``value, unit, place, line, words`` (the exact words around it),
    ``ids`` (the audit items that cover it) and, for table entries, ``part`` and
    ``name``. Not counted as numbers: equation, figure, table, section and reference
    labels, case and list labels, exponents (of powers and of scientific notation),
    and the index bounds and normalisations inside the displayed eqs (46)-(48),
    which are covered as equations.

:data:`PARTS`
    The theorem statements, proofs and tables, with the lines they occupy, so the
    coverage of each can be computed from the items' locations.
"""

__all__ = ["PRINTED", "AUDIT", "NUMBERS", "PARTS", "KINDS", "CHECKS"]

#: The kinds of audit item, in report order.
KINDS = ("agrees", "error", "slip", "conservative", "extraction", "remark", "unchecked")

#: How an item is checked.
CHECKS = ("symbolic", "numeric", "simulation", "reading")

PRINTED = {
    # ------------------------------------------------------------------ Section 2: the plant
    "eq (1)": "Eq(P_L*A, m*ddx_p + B*dx_p + f_d)",
    "eq (2)": "Eq(dP_L, 4*beta_e/V_t*(Q_L - A*dx_p - C_t*P_L))",
    "eq (3): Q_L": "k_t*u*sqrt(P_s - P_L*sign(u))",
    "eq (4)": ["x2", "x3", "R_1*x2 + R_2*u + F"],
    "eq (5): R1": "-4*A**2*beta_e/(m*V_t) + B**2/m**2",
    "eq (5): R2": "4*A*beta_e*k_t/(m*V_t)*sqrt(P_s - P_L*sign(u))",
    "eq (5): F": "phi*P_L - B/m*f_d + df_d",
    "eq (5): phi": "-4*A*beta_e*C_t/(m*V_t) - B*A/m**2",
    # line 68: "Note that R_1 and R_2 are certain constants": the coefficients said to be constant
    "Section 2: R1 and R2 are certain constants": ["R1", "R2"],
    "eq (6)": "Delta_R1*x2 + Delta_R2*u + F",
    "eq (7)": {"dx3": "f_k + R_2*u + f_u", "f_k": "R_1*x2"},
    # ------------------------------------------------------------------ Section 3.2: the CFO
    "eq (8): dx4": "fhat_u",
    "eq (9)": {"dz": ["z2", "z3", "f_k + R_2*u + L_e + z4", "lam*L_e"],
               "fhat_u": "L_e + z4",
               "L_e": "l3*(x1 - z1) + l2*(x2 - z2) + l1*(x3 - z3)",
               "f_k": "R_1*x2"},
    "eq (10)": ["z1", "z2", "z3", "L_e + z4"],
    "eq (11)": ["e_c2", "e_c3", "e_c4"],
    "eq (12)": "lam*l3*e_c1 + (l3 + lam*l2)*e_c2 + (l2 + lam*l1)*e_c3 + l1*e_c4",
    "eq (13)": "A_c*E_c + B*fhat_u",
    "eq (14): A_c": "Matrix([[0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1],"
                    " [-lam*l3, -l3 - lam*l2, -l2 - lam*l1, -l1]])",
    "eq (14): B": "Matrix([0, 0, 0, 1])",
    "eq (15)": ["l1*(lam*l1 + l2) - lam*l2 - l3",
                "l1*(lam*l1 + l2)*(lam*l2 + l3) - (l3 + lam*l2)**2 + lam*l1**2*l3"],
    # Theorem 1 (line 131): the steady-state estimation error of the lumped disturbance is zero
    "Theorem 1: steady-state estimation error": {"error": "e_c4", "limit": 0},
    "Theorem 1: zero steady-state error when this derivative of f_u vanishes": 4,
    "eq (16)": "s**4 + l1*s**3 + (l2 + lam*l1)*s**2 + (l3 + lam*l2)*s + lam*l3",
    "Theorem 1 proof: Routh array": [
        ["1", "l2 + lam*l1", "lam*l3"],
        ["l1", "l3 + lam*l2", "0"],
        ["l1*(lam*l1 + l2) - lam*l2 - l3", "lam*l3"],
        [("(l1*(lam*l1 + l2)*(lam*l2 + l3) - (l3 + lam*l2)**2 + lam*l1**2*l3)"
          "/(l1*(lam*l1 + l2) - lam*l2 - l3)")],
        ["lam*l3"],
    ],
    "eq (19)": {"error": "e_c4", "limit": 0},
    # Introduction (lines 21, 25) after ref. [45]: system types and the disturbance orders
    # k of t^k/k! estimated with zero steady-state error
    "Introduction: CFO system type": 3,
    "Introduction: ESO system type": 1,
    "Introduction: CFO zero steady-state error orders": [0, 1, 2],
    "Introduction: ESO zero steady-state error orders": [0],
    # lines 25 and 300: ESO gains amplify noise, and the ESO's largest gain is the larger one:
    # the observer the text implies amplifies measurement noise less
    "Section 4: observer with less noise amplification": "cfo",
    "eq (20)": "(s + omega)**2*(s + 4*omega)**2",
    "Remark 1: poles": ["-omega", "-omega", "-4*omega", "-4*omega"],
    "Remark 1: pole placement ensures stability": True,
    "eq (21)": [["l1", "10*omega"], ["l2 + lam*l1", "33*omega**2"],
                ["l3 + lam*l2", "40*omega**3"], ["lam*l3", "16*omega**4"]],
    "eq (22)": {"l1": "10*omega", "l2": "25*omega**2", "l3": "20*omega**3", "lam": "4*omega/5"},
    # ------------------------------------------------------------------ Section 3.3 and Theorem 2
    "eq (23)": ["x1 - x_d", "x2 - x_2d", "x3 - x_3d"],
    "eq (24)": "e1**2/2",
    "eq (25)": "e1*(e2 + x_2d - dx_d)",
    "eq (26)": "-k1*e1 + dx_d",
    "eq (27)": "-k1*e1**2 + e1*e2",
    "eq (28)": "V1 + e2**2/2",
    "eq (29)": "-k1*e1**2 + e1*e2 + e2*(e3 + x_3d - dx_2d)",
    "eq (30)": "-k2*e2 - e1 + dx_2d",
    "eq (31)": "-k1*e1**2 - k2*e2**2 + e2*e3",
    "eq (32)": "c1*e1 + c2*e2 + e3",
    "eq (33): dS, second line": "c1*(x2 - dx_d) + c2*(x3 + k1*(x2 - dx_d) - ddx_d) + f_k + R_2*u + x_4 - dx_3d",
    "eq (33): dS": "(c1 + c2*k1)*x2 + c2*x3 + x_4 + X_d + f_k + R_2*u",
    "eq (33): X_d": "-(c1 + c2*k1)*dx_d - c2*ddx_d - dx_3d",
    # the last term is printed \ddot{\ddot{x}}_d (four dots), entered as ddddx_d
    "eq (34): dx3d": "-(k1*k2 + 1)*x2 - (k1 + k2)*x3 + (k1*k2 + 1)*dx_d + (k1 + k2)*ddx_d + ddddx_d",
    "eq (35)": "S**2/2 + V2",
    "eq (36): dV3": ("-k1*e1**2 - (k2 + c2)*e2**2 + e2*S - c1*e1*e2"
                     " + S*((c1 + c2*k1)*x2 + c2*x3 + x_4 + X_d + f_k + R_2*u)"),
    "eq (37): u": "-((c1 + c2*k1)*x2 + c2*x3 + xhat_4 + X_d + f_k + k3*S)/R_2",
    "Theorem 2: conditions": ["k1 > c1/2", "k2 > (c1 + 1)/2", "k3 > 1/2"],
    "eq (38): dV3": "-k1*e1**2 - k2*e2**2 - k3*S**2 + e_c4*S + e2*S - c1*e1*e2",
    # eq (40): first line <= second line
    "eq (40)": ["-k1*e1**2 - k2*e2**2 - k3*S**2 + e2*S - c1*e1*e2",
                "-k1*e1**2 - k2*e2**2 - k3*S**2 + Abs(e2*S) + Abs(c1*e1*e2)"],
    # eq (41): each [left, right] with left <= right
    "eq (41)": [["Abs(e2*S)", "e2**2/2 + S**2/2"], ["Abs(c1*e1*e2)", "c1/2*e1**2 + c1/2*e2**2"]],
    # eq (42): V3' <= this
    "eq (42)": "-(k1 - c1/2)*e1**2 - (k2 - (c1 + 1)/2)*e2**2 - (k3 - 1/2)*S**2",
    # eq (43): V3' <= this
    "eq (43)": "-alpha0*V3",
    "eq (44): alpha0": "Min(k1 - c1/2, k2 - (c1 + 1)/2, k3 - 1/2)",
    # eq (45): V3(t) <= this, V3_0 = V3(0)
    "eq (45)": "V3_0*exp(-alpha0*t)",
    # ------------------------------------------------------------------ Section 4
    "Section 4: perturbed parameters": {"parameters": ["B", "C_t"], "coefficients": ["R1", "R2"]},
    "Section 4: perturbation": {"Delta_R1": "0.1*R_1*sin(pi*t)", "Delta_R2": "0.1*R_2*sin(pi*t)"},
    # Table 1 as printed: values in the printed units (sympy unit names; P_s in MPa)
    "Table 1": {"m": 30, "V_t": 2.398e-5, "beta_e": 7e8, "A": 9.047e-4,
                "k_t": 1e-8, "P_s": 10, "C_t": 3e-12, "B": 4e3},
    "Table 1: units": {"m": "kg", "V_t": "m**3", "beta_e": "Pa", "A": "m**2",
                       "k_t": "m**3/s/V/Pa**(1/2)", "P_s": "MPa", "C_t": "m**3/s/Pa", "B": "N*s/m"},
    "Section 4: BSMC gains": {"k1": 50.0, "k2": 100.0, "k3": 200.0, "c1": 20.0, "c2": 2000.0},
    "Section 4: CFO gains": {"omega": 450, "l1": 4.5e3, "l2": 5.0625e6, "l3": 1.8225e9, "lambda": 360},
    "Section 4: ESO gains": {"omega": 450,
                             "pattern": "(s + omega)**2*(s + 4*omega)**2",
                             "formulas": {"le1": "10*omega", "le2": "33*omega**2",
                                          "le3": "40*omega**3", "le4": "16*omega**4"},
                             "values": {"le1": 4.5e3, "le2": 6.6825e6, "le3": 3.645e9, "le4": 6.561e11}},
    "Section 4: ESO/CFO maximum gain ratio": 240,
    "Section 4: PID gains": {"kp": 550.0, "ki": 1600.0, "kd": 0.0},
    "Section 4.1: Case 1": {"x_d": "0.005*(1 - exp(-50*t))", "x_d(0)": 0, "x_d(inf)": 0.005,
                            "f_d": "350*sin(pi*t)"},
    "Section 4.2: Case 2": {"x_d": "0.05*sin(pi*t)", "f_d": "1000 + 3500*sin(pi*t)"},
    # eqs (46)-(48) with e[i] = e1(i), i = 1..N
    "eq (46)": "Sum(Abs(e[i]), (i, 1, N))/N",
    "eq (47)": "sqrt(Sum((Abs(e[i]) - E_MAE)**2, (i, 1, N))/N)",
    "eq (48)": "Sum(i*T_s*Abs(e[i]), (i, 1, N))",
    # Table 2 (Case 2) with the keys of ehss_design.simulation.metrics: eq (46) mae,
    # eq (47) rmse_eq47, eq (48) itae_eq48
    "Table 2: pid": {"mae": 5.44800e-3, "rmse_eq47": 2.53951e-3, "itae_eq48": 3.16250e1},
    "Table 2: eso": {"mae": 1.39804e-3, "rmse_eq47": 1.06401e-3, "itae_eq48": 1.14442e1},
    "Table 2: cfo": {"mae": 3.30503e-6, "rmse_eq47": 3.16826e-5, "itae_eq48": 6.0590e-3},
    "Table 2: units": {"mae": "m", "rmse_eq47": "m", "itae_eq48": "m"},
    "Section 4: E_MAE improvement CFO-BSMC vs PID (%)": 99.93,
    "Section 4: E_MAE improvement CFO-BSMC vs ESO-BSMC (%)": 99.76,
    "Section 4: E_RMSE improvement CFO-BSMC vs PID (%)": 98.75,
    "Section 4: E_RMSE improvement CFO-BSMC vs ESO-BSMC (%)": 97.02,
    # line 375: "the mean absolute error E_MAE of the proposed CFO-BSMC is increased by ..."
    "Section 4.2: E_MAE of CFO-BSMC increased by (%)": {"pid": 99.93, "eso": 99.76},
    # line 375: "all the indices of the proposed CFO-BSMC are the smallest"
    "Section 4.2: CFO-BSMC has the smallest of every index": True,
    # line 335 (Figure 8): smallest tracking error first
    "Section 4.2: tracking error ordering": ["cfo", "eso", "pid"],
    # line 384: "achieving a high-precision tracking control for sinusoidal trajectory"
    "Section 4.2: CFO-BSMC tracks the sinusoid with high precision": True,
    # lines 337 (Figure 9) and 388: ESO estimate lags, CFO estimate accurate
    "Section 4.2: the ESO estimate lags, the CFO estimate is accurate": True,
    # line 337 (Figure 10)
    "Section 4.2: control signals smooth, continuous and bounded": True,
    # line 309 (Figures 3-6): best tracking first, and the more accurate estimate
    "Section 4.1: tracking error ordering": ["cfo", "eso", "pid"],
    "Section 4.1: more accurate estimate": "cfo",
    "Conclusions: the CFO estimates the lumped disturbance accurately": True,
    # ------------------------------------------------------------------ Abstract, Introduction, Conclusions
    "Abstract: tracking accuracy improved by (%)": {"pid": 99.93, "eso": 99.76},
    "Introduction: tracking accuracy increased by (%)": {"pid": 99.93, "eso": 99.76},
    "Conclusions: tracking accuracy improved by (%)": {"pid": 99.93, "eso": 99.76},
    # contribution (2): "tracks the reference trajectory with no phase lag" [rad]
    "Introduction: phase lag of CFO-BSMC": 0,
}

#: The theorem statements, proofs and tables, by the lines they occupy in the extraction.
PARTS = (
    {"part": "Theorem 1", "lines": "127-131", "equations": (15,)},
    {"part": "Theorem 1 proof", "lines": "133-155", "equations": (16, 17, 18, 19)},
    {"part": "Theorem 2", "lines": "245", "equations": ()},
    {"part": "Theorem 2 proof", "lines": "247-281", "equations": tuple(range(38, 46))},
    {"part": "Table 1", "lines": "289-295", "equations": ()},
    {"part": "Table 2", "lines": "377-382", "equations": ()},
)


#: Every number printed in the Abstract, Section 4 and the Conclusions (see the module docstring).
NUMBERS = (
    {'value': 4, 'unit': 'order', 'place': 'abstract', 'line': 5,
     'words': 'a fourth-order compensation function observer (CFO) is constructed',
     'ids': ('abstract_fourth_order_cfo',)},
    {'value': 99.93, 'unit': '%', 'place': 'abstract', 'line': 5,
     'words': ('compared with PID and ESO-based BSMC methods, the tracking accuracy is improved '
               'by 99.93% and 99.76%, respectively'),
     'ids': ('abstract_pct_99_93', 'abstract_accuracy_wording')},
    {'value': 99.76, 'unit': '%', 'place': 'abstract', 'line': 5,
     'words': ('compared with PID and ESO-based BSMC methods, the tracking accuracy is improved '
               'by 99.93% and 99.76%, respectively'),
     'ids': ('abstract_pct_99_76', 'abstract_accuracy_wording')},
    {'value': 2, 'unit': 'cases', 'place': 'section4', 'line': 285,
     'words': 'two different working cases are simulated in the MATLAB/SIMULINK platform',
     'ids': ('sec4_simulation_settings',)},
    {'value': 0.1, 'unit': '-', 'place': 'section4', 'line': 287,
     'words': 'Delta R_1 = 0.1 R_1 sin(pi t)',
     'ids': ('sec4_perturbation_model', 'sec4_perturbation_attribution')},
    {'value': 3.141592653589793, 'unit': 'rad/s', 'place': 'section4', 'line': 287,
     'words': 'Delta R_1 = 0.1 R_1 sin(pi t)',
     'ids': ('sec4_perturbation_model', 'sec4_perturbation_attribution')},
    {'value': 0.1, 'unit': '-', 'place': 'section4', 'line': 287,
     'words': 'Delta R_2 = 0.1 R_2 sin(pi t)',
     'ids': ('sec4_perturbation_model', 'sec4_perturbation_attribution')},
    {'value': 3.141592653589793, 'unit': 'rad/s', 'place': 'section4', 'line': 287,
     'words': 'Delta R_2 = 0.1 R_2 sin(pi t)',
     'ids': ('sec4_perturbation_model', 'sec4_perturbation_attribution')},
    {'value': 30, 'unit': 'kg', 'place': 'table1', 'line': 292,
     'words': 'm (kg) 30',
     'ids': ('table1_m',), 'part': 'Table 1', 'name': 'm'},
    {'value': 1e-08, 'unit': 'm^3/s/V/Pa^(1/2)', 'place': 'table1', 'line': 292,
     'words': 'k_t (m^3/s/V/Pa^{1/2}) 1x10^{-8}',
     'ids': ('table1_kt',), 'part': 'Table 1', 'name': 'k_t'},
    {'value': 2.398e-05, 'unit': 'm^3', 'place': 'table1', 'line': 293,
     'words': 'V_t (m^3) 2.398x10^{-5}',
     'ids': ('table1_Vt',), 'part': 'Table 1', 'name': 'V_t'},
    {'value': 10, 'unit': 'MPa', 'place': 'table1', 'line': 293,
     'words': 'P_s (MPa) 10',
     'ids': ('table1_Ps',), 'part': 'Table 1', 'name': 'P_s'},
    {'value': 700000000.0, 'unit': 'Pa', 'place': 'table1', 'line': 294,
     'words': 'beta_e (Pa) 7x10^8',
     'ids': ('table1_beta_e',), 'part': 'Table 1', 'name': 'beta_e'},
    {'value': 3e-12, 'unit': 'm^3/s/Pa', 'place': 'table1', 'line': 294,
     'words': 'C_t (m^3/s/Pa) 3x10^{-12}',
     'ids': ('table1_Ct',), 'part': 'Table 1', 'name': 'C_t'},
    {'value': 0.0009047, 'unit': 'm^2', 'place': 'table1', 'line': 295,
     'words': 'A (m^2) 9.047x10^{-4}',
     'ids': ('table1_A',), 'part': 'Table 1', 'name': 'A'},
    {'value': 4000.0, 'unit': 'N s/m', 'place': 'table1', 'line': 295,
     'words': 'B (N s m^-1) 4x10^3',
     'ids': ('table1_B',), 'part': 'Table 1', 'name': 'B'},
    {'value': 50, 'unit': '-', 'place': 'section4', 'line': 299,
     'words': 'k_1 = 50',
     'ids': ('sec4_bsmc_gains',)},
    {'value': 100, 'unit': '-', 'place': 'section4', 'line': 299,
     'words': 'k_2 = 100',
     'ids': ('sec4_bsmc_gains',)},
    {'value': 200, 'unit': '-', 'place': 'section4', 'line': 299,
     'words': 'k_3 = 200',
     'ids': ('sec4_bsmc_gains',)},
    {'value': 20, 'unit': '-', 'place': 'section4', 'line': 299,
     'words': 'c_1 = 20',
     'ids': ('sec4_bsmc_gains',)},
    {'value': 2000, 'unit': '-', 'place': 'section4', 'line': 299,
     'words': 'c_2 = 2000',
     'ids': ('sec4_bsmc_gains',)},
    {'value': 450, 'unit': 'rad/s', 'place': 'section4', 'line': 299,
     'words': 'The bandwidth of the proposed CFO in Remark 1 is chosen as omega = 450',
     'ids': ('sec4_cfo_gains',)},
    {'value': 4500.0, 'unit': '1/s', 'place': 'section4', 'line': 299,
     'words': 'l_1 = 4.5x10^3',
     'ids': ('sec4_cfo_gains',)},
    {'value': 5062500.0, 'unit': '1/s^2', 'place': 'section4', 'line': 299,
     'words': 'l_2 = 5.0625x10^6',
     'ids': ('sec4_cfo_gains',)},
    {'value': 1822500000.0, 'unit': '1/s^3', 'place': 'section4', 'line': 299,
     'words': 'l_3 = 1.8225x10^9',
     'ids': ('sec4_cfo_gains',)},
    {'value': 360, 'unit': '1/s', 'place': 'section4', 'line': 299,
     'words': 'lambda = 360',
     'ids': ('sec4_cfo_gains',)},
    {'value': 4, 'unit': '-', 'place': 'section4', 'line': 300,
     'words': '(s + omega)^2 (s + 4 omega)^2 = 0',
     'ids': ('sec4_eso_gains',)},
    {'value': 450, 'unit': 'rad/s', 'place': 'section4', 'line': 300,
     'words': 'The bandwidth is also chosen as omega = 450',
     'ids': ('sec4_eso_gains',)},
    {'value': 10, 'unit': '-', 'place': 'section4', 'line': 300,
     'words': 'l_e1 = 10 omega = 4.5x10^3',
     'ids': ('sec4_eso_gains',)},
    {'value': 4500.0, 'unit': '1/s', 'place': 'section4', 'line': 300,
     'words': 'l_e1 = 10 omega = 4.5x10^3',
     'ids': ('sec4_eso_gains',)},
    {'value': 33, 'unit': '-', 'place': 'section4', 'line': 300,
     'words': 'l_e2 = 33 omega^2 = 6.6825x10^6',
     'ids': ('sec4_eso_gains',)},
    {'value': 6682500.0, 'unit': '1/s^2', 'place': 'section4', 'line': 300,
     'words': 'l_e2 = 33 omega^2 = 6.6825x10^6',
     'ids': ('sec4_eso_gains',)},
    {'value': 40, 'unit': '-', 'place': 'section4', 'line': 300,
     'words': 'l_e3 = 40 omega^3 = 3.645x10^9',
     'ids': ('sec4_eso_gains',)},
    {'value': 3645000000.0, 'unit': '1/s^3', 'place': 'section4', 'line': 300,
     'words': 'l_e3 = 40 omega^3 = 3.645x10^9',
     'ids': ('sec4_eso_gains',)},
    {'value': 16, 'unit': '-', 'place': 'section4', 'line': 300,
     'words': 'l_e4 = 16 omega^4 = 6.561x10^11',
     'ids': ('sec4_eso_gains',)},
    {'value': 656100000000.0, 'unit': '1/s^4', 'place': 'section4', 'line': 300,
     'words': 'l_e4 = 16 omega^4 = 6.561x10^11',
     'ids': ('sec4_eso_gains',)},
    {'value': 240, 'unit': '-', 'place': 'section4', 'line': 300,
     'words': 'Note that the maximum gain of the ESO is 240 times that of the CFO',
     'ids': ('sec4_gain_ratio_240',)},
    {'value': 550, 'unit': '-', 'place': 'section4', 'line': 301,
     'words': 'k_p = 550',
     'ids': ('sec4_pid_gains',)},
    {'value': 1600, 'unit': '-', 'place': 'section4', 'line': 301,
     'words': 'k_i = 1600',
     'ids': ('sec4_pid_gains',)},
    {'value': 0, 'unit': '-', 'place': 'section4', 'line': 301,
     'words': 'k_d = 0',
     'ids': ('sec4_pid_gains', 'sec4_pid_kd_zero')},
    {'value': 0, 'unit': 'm', 'place': 'section4', 'line': 305,
     'words': 'an exponential signal whose initial state is zero',
     'ids': ('sec4_case1_definition',)},
    {'value': 0.005, 'unit': 'm', 'place': 'section4', 'line': 305,
     'words': 'steady state is 0.005 m',
     'ids': ('sec4_case1_definition',)},
    {'value': 0.005, 'unit': 'm', 'place': 'section4', 'line': 305,
     'words': 'x_d = 0.005(1 - e^{-50t}) m',
     'ids': ('sec4_case1_definition',)},
    {'value': 1, 'unit': '-', 'place': 'section4', 'line': 305,
     'words': 'x_d = 0.005(1 - e^{-50t}) m',
     'ids': ('sec4_case1_definition',)},
    {'value': 50, 'unit': '1/s', 'place': 'section4', 'line': 305,
     'words': 'x_d = 0.005(1 - e^{-50t}) m',
     'ids': ('sec4_case1_definition',)},
    {'value': 350, 'unit': 'N', 'place': 'section4', 'line': 305,
     'words': 'f_d = 350 sin(pi t) N',
     'ids': ('sec4_case1_definition',)},
    {'value': 3.141592653589793, 'unit': 'rad/s', 'place': 'section4', 'line': 305,
     'words': 'f_d = 350 sin(pi t) N',
     'ids': ('sec4_case1_definition',)},
    {'value': 0.05, 'unit': 'm', 'place': 'section4', 'line': 333,
     'words': 'x_d = 0.05 sin(pi t) m',
     'ids': ('sec4_case2_definition',)},
    {'value': 3.141592653589793, 'unit': 'rad/s', 'place': 'section4', 'line': 333,
     'words': 'x_d = 0.05 sin(pi t) m',
     'ids': ('sec4_case2_definition',)},
    {'value': 1000, 'unit': 'N', 'place': 'section4', 'line': 333,
     'words': 'f_d = 1000 + 3500 sin(pi t) N',
     'ids': ('sec4_case2_definition',)},
    {'value': 3500, 'unit': 'N', 'place': 'section4', 'line': 333,
     'words': 'f_d = 1000 + 3500 sin(pi t) N',
     'ids': ('sec4_case2_definition',)},
    {'value': 3.141592653589793, 'unit': 'rad/s', 'place': 'section4', 'line': 333,
     'words': 'f_d = 1000 + 3500 sin(pi t) N',
     'ids': ('sec4_case2_definition',)},
    {'value': 99.93, 'unit': '%', 'place': 'section4', 'line': 375,
     'words': 'the mean absolute error E_MAE of the proposed CFO-BSMC is increased by 99.93% and 99.76%',
     'ids': ('sec4_mae_pct_vs_pid', 'sec4_mae_increased_wording')},
    {'value': 99.76, 'unit': '%', 'place': 'section4', 'line': 375,
     'words': 'the mean absolute error E_MAE of the proposed CFO-BSMC is increased by 99.93% and 99.76%',
     'ids': ('sec4_mae_pct_vs_eso', 'sec4_mae_increased_wording')},
    {'value': 98.75, 'unit': '%', 'place': 'section4', 'line': 375,
     'words': 'the the root mean square error E_RMSE is improved by 98.75% and 97.02%',
     'ids': ('sec4_rmse_pct_vs_pid',)},
    {'value': 97.02, 'unit': '%', 'place': 'section4', 'line': 375,
     'words': 'the the root mean square error E_RMSE is improved by 98.75% and 97.02%',
     'ids': ('sec4_rmse_pct_vs_eso',)},
    {'value': 0.005448, 'unit': 'm', 'place': 'table2', 'line': 380,
     'words': 'PID ([12]) 5.44800x10^{-3}',
     'ids': ('table2_pid_row',), 'part': 'Table 2', 'name': 'pid/mae'},
    {'value': 0.00253951, 'unit': 'm', 'place': 'table2', 'line': 380,
     'words': 'PID ([12]) 2.53951x10^{-3}',
     'ids': ('table2_pid_row',), 'part': 'Table 2', 'name': 'pid/rmse_eq47'},
    {'value': 31.625, 'unit': 'm', 'place': 'table2', 'line': 380,
     'words': 'PID ([12]) 3.16250x10^1',
     'ids': ('table2_pid_row',), 'part': 'Table 2', 'name': 'pid/itae_eq48'},
    {'value': 0.00139804, 'unit': 'm', 'place': 'table2', 'line': 381,
     'words': 'ESO-BSMC ([47]) 1.39804x10^{-3}',
     'ids': ('table2_eso_row',), 'part': 'Table 2', 'name': 'eso/mae'},
    {'value': 0.00106401, 'unit': 'm', 'place': 'table2', 'line': 381,
     'words': 'ESO-BSMC ([47]) 1.06401x10^{-3}',
     'ids': ('table2_eso_row',), 'part': 'Table 2', 'name': 'eso/rmse_eq47'},
    {'value': 11.4442, 'unit': 'm', 'place': 'table2', 'line': 381,
     'words': 'ESO-BSMC ([47]) 1.14442x10^1',
     'ids': ('table2_eso_row',), 'part': 'Table 2', 'name': 'eso/itae_eq48'},
    {'value': 3.30503e-06, 'unit': 'm', 'place': 'table2', 'line': 382,
     'words': 'CFO-BSMC (Proposed) 3.30503x10^{-6}',
     'ids': ('table2_cfo_row',), 'part': 'Table 2', 'name': 'cfo/mae'},
    {'value': 3.16826e-05, 'unit': 'm', 'place': 'table2', 'line': 382,
     'words': 'CFO-BSMC (Proposed) 3.16826x10^{-5}',
     'ids': ('table2_cfo_row',), 'part': 'Table 2', 'name': 'cfo/rmse_eq47'},
    {'value': 0.006059, 'unit': 'm', 'place': 'table2', 'line': 382,
     'words': 'CFO-BSMC (Proposed) 6.0590x10^{-3}',
     'ids': ('table2_cfo_row',), 'part': 'Table 2', 'name': 'cfo/itae_eq48'},
    {'value': 4, 'unit': 'order', 'place': 'conclusions', 'line': 388,
     'words': 'a fourth-order CFO was presented to estimate the lumped disturbance accurately',
     'ids': ('abstract_fourth_order_cfo',)},
    {'value': 99.93, 'unit': '%', 'place': 'conclusions', 'line': 388,
     'words': ('compared with PID and ESO-based BSMC methods, the tracking accuracy was '
               'improved by 99.93% and 99.76% respectively'),
     'ids': ('concl_pct_99_93', 'concl_accuracy_wording')},
    {'value': 99.76, 'unit': '%', 'place': 'conclusions', 'line': 388,
     'words': ('compared with PID and ESO-based BSMC methods, the tracking accuracy was '
               'improved by 99.93% and 99.76% respectively'),
     'ids': ('concl_pct_99_76', 'concl_accuracy_wording')},
)

#: The reconciled audit items (see the module docstring), in the reviewers' order.
AUDIT = (
    {
        'id': 'eq1_force_balance',
        'item': 'eq (1)',
        'equations': (1,),
        'place': 'equation',
        'location': '46',
        'printed': "P_L A = m x_p'' + B x_p' + f_d",
        'kind': 'agrees',
        'check': 'symbolic',
        'note': ('Force balance with viscous friction B and lumped load/friction f_d; used unchanged in '
                 '/tmp/reconcile/plant.py.'),
        'found_by': ('A', 'B'),
    },
    {
        'id': 'eq2_pressure_dynamics',
        'item': 'eq (2)',
        'equations': (2,),
        'place': 'equation',
        'location': '50',
        'printed': "P_L' = 4 beta_e/V_t (Q_L - A x_p' - C_t P_L)",
        'kind': 'agrees',
        'check': 'symbolic',
        'note': "Standard Merritt form (V_t/(4 beta_e)) P_L' = Q_L - A v - C_t P_L.",
        'found_by': ('A', 'B'),
    },
    {
        'id': 'eq3_QL',
        'item': 'eq (3): Q_L',
        'equations': (3,),
        'place': 'equation',
        'location': '56',
        'printed': 'Q_L = k_t u sqrt(P_S - P_L sign u)',
        'kind': 'agrees',
        'check': 'symbolic',
        'note': ('Critically centred symmetric valve with x_v = k_i u, k_i > 0, so sign x_v = sign u. '
                 'Units: k_t [m^3/(s V Pa^1/2)] x V x Pa^1/2 = m^3/s, consistent with Table 1. Valid only '
                 'while |P_L| < P_s; along the Case-2 reference max|P_L|/P_s = 0.502 (plant.py).'),
        'found_by': ('A', 'B'),
    },
    {
        'id': 'eq3_kt_definition',
        'item': 'eq (3): k_t definition and area gradient omega',
        'equations': (3,),
        'place': 'equation',
        'location': '58',
        'printed': "k_t = k_i C_d sqrt(2/rho); 'omega is the area gradient of the servo valve'",
        'kind': 'slip',
        'check': 'reading',
        'note': ('The area gradient omega is defined in the same sentence but is missing from the formula. '
                 "Dimensions: k_i C_d sqrt(2/rho) has m^2.5 kg^-0.5 V^-1, Table 1's k_t unit m^3/(s V "
                 'Pa^1/2) = m^3.5 kg^-0.5 V^-1: one length (the area gradient, m) is missing. No downstream '
                 'effect (k_t is given numerically in Table 1). Possibly an extraction loss of the symbol '
                 'omega; the typeset PDF would decide, but both audits and this reconciliation class it as '
                 'a slip.'),
        'found_by': ('A', 'B'),
        'reading': ('k_t = k_i C_d omega sqrt(1/rho) (factor 2 depends on the P_L convention); omega must '
                    'appear'),
    },
    {
        'id': 'notation_clashes',
        'item': 'Sections 2-4: symbols with two meanings (omega, k_i, B)',
        'equations': (1, 3, 13, 14, 20),
        'place': 'section2',
        'location': '54, 58, 119-123, 161, 301',
        'printed': ('omega = valve area gradient (line 58) and observer bandwidth (eq 20); k_i = spool gain '
                    '(x_v = k_i u) and PID integral gain (k_i = 1600); B = viscous coefficient (eq 1) and '
                    'input vector of (13)-(14)'),
        'kind': 'slip',
        'check': 'reading',
        'note': ('Three symbols carry two meanings each; no stated result changes. (A listed this '
                 'separately; B noted the same clashes inside its eq (3) and eq (13) items - same kind, '
                 'merged.)'),
        'found_by': ('A', 'B'),
        'reading': 'distinct symbols',
    },
    {
        'id': 'eq4_state_space',
        'item': 'eq (4)',
        'equations': (4,),
        'place': 'equation',
        'location': '62',
        'printed': "x1' = x2, x2' = x3, x3' = R1 x2 + R2 u + F",
        'kind': 'agrees',
        'check': 'symbolic',
        'note': ("Differentiating (1), inserting (2)-(3) and eliminating x_p'' with (1) gives x_p''' = R1 "
                 'x2 + R2 u + F (plant.py; R1, R2 differences 0).'),
        'found_by': ('A', 'B'),
    },
    {
        'id': 'eq5_R1',
        'item': 'eq (5): R1',
        'equations': (5,),
        'place': 'equation',
        'location': '66',
        'printed': 'R1 = -4A^2 beta_e/(m V_t) + B^2/m^2',
        'kind': 'agrees',
        'check': 'symbolic',
        'note': 'sympy difference 0. B^2/m^2 = 1.7778e4 is 0.561 % of |R1|.',
        'found_by': ('A', 'B'),
    },
    {
        'id': 'eq5_R2',
        'item': 'eq (5): R2',
        'equations': (5,),
        'place': 'equation',
        'location': '66',
        'printed': 'R2 = 4A beta_e k_t/(m V_t) sqrt(P_S - P_L sign u)',
        'kind': 'agrees',
        'check': 'symbolic',
        'note': 'sympy difference 0.',
        'found_by': ('A', 'B'),
    },
    {
        'id': 'eq5_phi',
        'item': 'eq (5): phi',
        'equations': (5,),
        'place': 'equation',
        'location': '66',
        'printed': 'phi = -4A beta_e C_t/(m V_t) - BA/m^2',
        'kind': 'agrees',
        'check': 'symbolic',
        'note': 'sympy difference 0.',
        'found_by': ('A', 'B'),
    },
    {
        'id': 'eq5_F',
        'item': 'eq (5): F',
        'equations': (5,),
        'place': 'equation',
        'location': '66',
        'printed': "F = phi P_L - (B/m) f_d + f_d'",
        'kind': 'error',
        'check': 'symbolic',
        'note': ("d/dt of (1): m x3' = A P_L' - B x3 - f_d'; with x3 = (A P_L - B x2 - f_d)/m the term "
                 "-(B/m) x3 contributes -(BA/m^2) P_L + (B^2/m^2) x2 + (B/m^2) f_d, and -f_d'/m remains. "
                 "printed - derived = -(B/m + B/m^2) f_d + (1 + 1/m) f_d' (plant.py). Both load terms have "
                 'wrong sign and scaling. Harmless to the design because F is lumped into f_u and '
                 'estimated, but the printed model is false.'),
        'found_by': ('A', 'B'),
    },
    {
        'id': 'sec2_R1_R2_constants',
        'item': "Section 2: 'R_1 and R_2 are certain constants'",
        'equations': (5,),
        'place': 'section2',
        'location': '68',
        'printed': 'R_1 and R_2 are certain constants',
        'kind': 'error',
        'check': 'symbolic',
        'note': ('dR2/dP_L = -2 A beta_e k_t sg/(V_t m sqrt(P_s - P_L sg)) != 0 (plant.py). Along the '
                 'Case-2 reference |P_L| reaches 0.502 P_s, so R2/R2(P_L=0) ranges over [0.706, 1.226] (-29 '
                 '%/+23 %). Only R2 at a fixed P_L is a constant; the remainder must be absorbed into Delta '
                 'R2 u, i.e. into f_u (see eq37_R2_dependence and eq5_6_fu_state_dependence). No numerical '
                 'result of the paper changes.'),
        'found_by': ('A', 'B'),
    },
    {
        'id': 'eq5_6_fu_state_dependence',
        'item': 'eqs (5)-(7): F and f_u are state- and input-dependent',
        'equations': (5, 6, 7),
        'place': 'section2',
        'location': '66-78',
        'printed': ("F 'includes unmodeled dynamics such as frictions and unknown external disturbances'; "
                    'f_u treated as an (external) lumped disturbance'),
        'kind': 'remark',
        'check': 'reading',
        'note': ('f_u is a function of the states (x2, x3 through P_L) and of the control u (Delta R2 u, '
                 'and u contains xhat4), not an exogenous signal. Theorem 1 nevertheless treats it as an '
                 'external input with vanishing 4th derivative, and Theorem 2 uses Theorem 1 as if observer '
                 'and tracking loops were decoupled: a hidden separation assumption.'),
        'found_by': ('A', 'B'),
        'reading': ('F = phi P_L + ... with P_L = (m x3 + B x2 + f_d)/A; f_u also contains Delta R1 x2 and '
                    'Delta R2 u'),
    },
    {
        'id': 'eq6_lumped_disturbance',
        'item': 'eq (6)',
        'equations': (6,),
        'place': 'equation',
        'location': '72',
        'printed': 'f_u = Delta R1 x2 + Delta R2 u + F',
        'kind': 'agrees',
        'check': 'symbolic',
        'note': 'Definition.',
        'found_by': ('A', 'B'),
    },
    {
        'id': 'eq7_nominal_model',
        'item': 'eq (7)',
        'equations': (7,),
        'place': 'equation',
        'location': '76-78',
        'printed': "x3' = f_k + R2 u + f_u, f_k = R1 x2",
        'kind': 'agrees',
        'check': 'symbolic',
        'note': 'f_k + R2 u + f_u = (R1 + dR1) x2 + (R2 + dR2) u + F.',
        'found_by': ('A', 'B'),
    },
    {
        'id': 'eq4_eq7_R_notation',
        'item': 'eqs (4)/(7): meaning of R_1, R_2',
        'equations': (4, 7),
        'place': 'section2',
        'location': '62-78',
        'printed': ("the same symbols R_1, R_2 denote the true coefficients in (4) and the nominal, 'known' "
                    'ones in (7)'),
        'kind': 'slip',
        'check': 'reading',
        'note': 'Inconsistent notation only; the lumped-disturbance construction (6)-(7) is correct.',
        'found_by': ('A', 'B'),
        'reading': '(4) should read (R1 + dR1) x2 + (R2 + dR2) u + F, or (7) should use nominal symbols',
    },
    {
        'id': 'sec3_crossref_eq4',
        'item': "Section 3.2: 'expanding f_u in (4)'",
        'equations': (4, 7, 8),
        'place': 'section3',
        'location': '95',
        'printed': 'expanding f_u in (4) as a new state, x_4 = f_u',
        'kind': 'slip',
        'check': 'reading',
        'note': '(4) contains F, the lumped disturbance f_u is introduced in (6)-(7). Wrong cross-reference.',
        'found_by': ('A', 'B'),
        'reading': 'f_u appears in (7), not in (4)',
    },
    {
        'id': 'eq8_dx4',
        'item': "eq (8): x4'",
        'equations': (8,),
        'place': 'equation',
        'location': '97',
        'printed': "x4' = fhat_u",
        'kind': 'slip',
        'check': 'symbolic',
        'note': ("x4 = f_u, so x4' = f_u'; fhat_u is the CFO output of (9), which the plant does not see. "
                 'The proof itself uses the intended reading: differentiating (13) three times gives B '
                 "f_u'''' in (17), which only follows from B f_u'. Hat-for-dot typo (possibly extraction of "
                 '\\dot as \\hat; the typeset PDF could tell).'),
        'found_by': ('A', 'B'),
    },
    {
        'id': 'eq9_cfo',
        'item': 'eq (9)',
        'equations': (9,),
        'place': 'equation',
        'location': '101-103',
        'printed': ("z1'=z2, z2'=z3, z3'=f_k+R2u+L e_c+z4, z4'=lambda L e_c, fhat_u = L e_c + z4, "
                    'L=[l3,l2,l1], e_c = x - z (first three states)'),
        'kind': 'agrees',
        'check': 'symbolic',
        'note': 'Consistent with (10)-(14) (observer.py).',
        'found_by': ('A', 'B'),
    },
    {
        'id': 'eq9_measurement_requirement',
        'item': 'eq (9)/(37): full-state measurement (velocity and acceleration)',
        'equations': (9, 23, 37),
        'place': 'section3',
        'location': '103, 239',
        'printed': 'e_c = [x1 - z1, x2 - z2, x3 - z3]^T; (37) uses x2, x3',
        'kind': 'remark',
        'check': 'reading',
        'note': ('The CFO needs x2 and x3 = acceleration as measurements; the paper only says the CFO '
                 "'fully utilizes system state information'. Noise consequence (noise.py): x1-noise -> "
                 'estimate transfer of the CFO is 1.8225e9 s^3 (s+360)/((s+450)^2(s+1800)^2), i.e. the '
                 "ESO's 6.561e11 s^3/((s+450)^2(s+1800)^2) times (s+360)/360; peak gain 1.82e9 (CFO) vs "
                 '1.73e8 (ESO).'),
        'found_by': ('A', 'B'),
        'reading': ('requires measuring position, velocity and acceleration (and P_L if R2 is evaluated on '
                    'line); never stated as an assumption'),
    },
    {
        'id': 'eq10_estimates',
        'item': 'eq (10)',
        'equations': (10,),
        'place': 'equation',
        'location': '107',
        'printed': 'xhat_i = z_i (i=1..3), xhat4 = fhat_u = L e_c + z4',
        'kind': 'agrees',
        'check': 'symbolic',
        'note': 'Consistent with (9).',
        'found_by': ('A', 'B'),
    },
    {
        'id': 'eq11_error_dynamics',
        'item': 'eq (11)',
        'equations': (11,),
        'place': 'equation',
        'location': '111',
        'printed': "e_c1' = e_c2, e_c2' = e_c3, e_c3' = ... = e_c4",
        'kind': 'agrees',
        'check': 'symbolic',
        'note': "x3' - z3' = x4 - (L e_c + z4) = x4 - xhat4 = e_c4.",
        'found_by': ('A', 'B'),
    },
    {
        'id': 'eq12_xhat4_rate',
        'item': 'eq (12)',
        'equations': (12,),
        'place': 'equation',
        'location': '115',
        'printed': "xhat4' = lambda l3 e_c1 + (l3 + lambda l2) e_c2 + (l2 + lambda l1) e_c3 + l1 e_c4",
        'kind': 'agrees',
        'check': 'symbolic',
        'note': ('d/dt(L e_c + z4) = l3 e_c2 + l2 e_c3 + l1 e_c4 + lambda L e_c; sympy difference 0 '
                 '(observer.py).'),
        'found_by': ('A', 'B'),
    },
    {
        'id': 'eq13_error_system',
        'item': 'eq (13)',
        'equations': (13,),
        'place': 'equation',
        'location': '119-121',
        'printed': "E_c' = A_c E_c + B fhat_u",
        'kind': 'slip',
        'check': 'symbolic',
        'note': ("e_c4' = f_u' - xhat4'; sympy residual of [e2, e3, e4, f_u' - xhat4'] - (A_c E + B f_u') "
                 'is 0 (observer.py). Same hat-for-dot as (8). Also E_c = [e_c1^T, ...]^T transposes '
                 'scalars (cosmetic).'),
        'found_by': ('A', 'B'),
    },
    {
        'id': 'eq14_Ac',
        'item': 'eq (14): A_c',
        'equations': (14,),
        'place': 'equation',
        'location': '123',
        'printed': 'companion matrix with last row [-lambda l3, -l3 - lambda l2, -l2 - lambda l1, -l1]',
        'kind': 'agrees',
        'check': 'symbolic',
        'note': 'From (11)-(12).',
        'found_by': ('A', 'B'),
    },
    {
        'id': 'eq14_B',
        'item': 'eq (14): B',
        'equations': (14,),
        'place': 'equation',
        'location': '123',
        'printed': 'B = [0, 0, 0, 1]^T',
        'kind': 'agrees',
        'check': 'symbolic',
        'note': '(The letter B is also the viscous coefficient; see notation_clashes.)',
        'found_by': ('A', 'B'),
    },
    {
        'id': 'theorem1_hypothesis',
        'item': "Theorem 1: hypothesis 'f_u is fourth-order infinitesimal'",
        'equations': (13, 17),
        'place': 'theorem',
        'location': '127, 141',
        'printed': "f_u is fourth-order infinitesimal, i.e. f_u'''' = 0",
        'kind': 'remark',
        'check': 'reading',
        'note': ('Non-standard wording for f_u^(4) = 0 (f_u a cubic in t). (i) f_u depends on x2, P_L and u '
                 '(which contains xhat4), so the assumption is circular. (ii) In Section 4, f_u contains '
                 'sin(pi t) terms; d^4/dt^4 of 1000 + 3500 sin(pi t) = 3500 pi^4 sin(pi t) != 0 '
                 '(observer.py), so the zero-error conclusion does not apply to the simulations; there the '
                 'error is only small: |e_c4/f_u|(j pi) = 1.485e-10 at omega = 450.'),
        'found_by': ('A', 'B'),
        'reading': 'a condition on a closed-loop signal; violated in both simulated cases',
    },
    {
        'id': 'eq15_first_inequality',
        'item': 'eq (15): first inequality',
        'equations': (15,),
        'place': 'theorem',
        'location': '129',
        'printed': 'l1(lambda l1 + l2) - lambda l2 - l3 > 0',
        'kind': 'agrees',
        'check': 'symbolic',
        'note': ('a1 = l1, a2 = l2 + lambda l1, a3 = l3 + lambda l2, a4 = lambda l3; printed - (a1 a2 - a3) '
                 '= 0.'),
        'found_by': ('A', 'B'),
    },
    {
        'id': 'eq15_second_inequality',
        'item': 'eq (15): second inequality',
        'equations': (15,),
        'place': 'theorem',
        'location': '129',
        'printed': 'l1(lambda l1 + l2)(lambda l2 + l3) - (l3 + lambda l2)^2 + lambda l1^2 l3 > 0',
        'kind': 'error',
        'check': 'symbolic',
        'note': ('printed - derived = 2 lambda l1^2 l3 > 0, so the printed condition is weaker than Hurwitz '
                 "and admits unstable gains. Counterexamples (both audits' checked here, observer.py): "
                 '(l1,l2,l3,lambda) = (3,1,10,2): printed 9 > 0, 288 > 0, true -72, roots 0.277 +/- 2.014j; '
                 '(2,1,4,1): printed 1 > 0, 21 > 0, true -11, roots 0.217 +/- 1.520j. Random log-uniform '
                 'sample: 1332 of 9721 gain sets satisfying printed (15) are unstable. Theorem 1 as stated '
                 'is false. The gains (22) satisfy the correct condition (10000 omega^6 > 0; printed form '
                 'gives 13200 omega^6), so the simulations are unaffected.'),
        'found_by': ('A', 'B'),
    },
    {
        'id': 'theorem1_conclusion',
        'item': "Theorem 1: conclusion 'CFO is exponentially stable, steady-state estimation error zero'",
        'equations': (13, 16, 19),
        'place': 'theorem',
        'location': '131',
        'printed': ('the CFO is exponentially stable and the steady-state estimation error of the lumped '
                    'disturbance is zero'),
        'kind': 'remark',
        'check': 'symbolic',
        'note': ('e_c1/f_u = s/p(s) (observer.py): for f_u = a t, e_c1 -> a/(lambda l3); for f_u = t^2, '
                 "e_c1 grows like 2t/(lambda l3). So within the theorem's own disturbance class the "
                 "observer states z1..z3 do not converge to x1..x3; only e_c4 -> 0 is shown. 'Exponentially "
                 "stable' is a statement about the homogeneous error system, and under (15) as printed it "
                 'is not even guaranteed (see eq15_second_inequality).'),
        'found_by': ('B',),
    },
    {
        'id': 'eq16_char_poly',
        'item': 'eq (16)',
        'equations': (16,),
        'place': 'proof',
        'location': '135',
        'printed': 's^4 + l1 s^3 + (l2 + lambda l1) s^2 + (l3 + lambda l2) s + lambda l3',
        'kind': 'agrees',
        'check': 'symbolic',
        'note': 'sympy difference 0 (observer.py).',
        'found_by': ('A', 'B'),
    },
    {
        'id': 'routh_rows_s4_s3_s0',
        'item': 'Theorem 1 proof: Routh array s^4, s^3, s^0 rows',
        'equations': (16,),
        'place': 'proof',
        'location': '139',
        'printed': '[1, l2 + lambda l1, lambda l3]; [l1, l3 + lambda l2, 0]; [lambda l3]',
        'kind': 'agrees',
        'check': 'symbolic',
        'note': 'Routh recursion.',
        'found_by': ('A', 'B'),
    },
    {
        'id': 'routh_row_s2',
        'item': 'Theorem 1 proof: Routh array s^2 row',
        'equations': (15, 16),
        'place': 'proof',
        'location': '139',
        'printed': '[l1(lambda l1 + l2) - lambda l2 - l3, lambda l3]',
        'kind': 'slip',
        'check': 'symbolic',
        'note': ('The first entry is l1 times the Routh entry (division by l1 omitted) while the second is '
                 'unscaled; since l1 > 0 the sign, hence the first condition of (15), is unchanged.'),
        'found_by': ('A', 'B'),
    },
    {
        'id': 'routh_row_s1',
        'item': 'Theorem 1 proof: Routh array s^1 row',
        'equations': (15, 16),
        'place': 'proof',
        'location': '139',
        'printed': ('[l1(lambda l1 + l2)(lambda l2 + l3) - (l3 + lambda l2)^2 + lambda l1^2 l3] / '
                    '[l1(lambda l1 + l2) - lambda l2 - l3]'),
        'kind': 'error',
        'check': 'symbolic',
        'note': ('c1 = (b1 a3 - a1 b2)/b1 with b1 = (a1 a2 - a3)/a1, b2 = a4 gives (a1 a2 a3 - a3^2 - a1^2 '
                 'a4)/(a1 a2 - a3): the sign of lambda l1^2 l3 is wrong (difference 2 lambda l1^2 l3/(a1a2 '
                 '- a3)). Source of the eq (15) error.'),
        'found_by': ('A', 'B'),
    },
    {
        'id': 'thm1_proof_crossref_eq9',
        'item': "Theorem 1 proof: 'i.e., inequalities (9) hold'",
        'equations': (9, 15),
        'place': 'proof',
        'location': '141',
        'printed': 'all the elements in the first column ... are positive, i.e., inequalities (9) hold',
        'kind': 'slip',
        'check': 'reading',
        'note': '(9) is the observer; the Routh conditions are (15). Wrong cross-reference.',
        'found_by': ('A', 'B'),
        'reading': 'inequalities (15)',
    },
    {
        'id': 'thm1_proof_routh_criterion',
        'item': 'Theorem 1 proof: Routh criterion statement',
        'equations': (15, 16),
        'place': 'proof',
        'location': '141',
        'printed': ('the system with A_c is exponentially stable if all the elements in the first column of '
                    'the Routh array are positive'),
        'kind': 'agrees',
        'check': 'reading',
        'note': ('l1 > 0 and lambda l3 > 0 hold for positive gains, so only the s^2 and s^1 entries matter. '
                 '(The entries themselves: routh_row_s1.)'),
        'found_by': ('A',),
        'reading': 'correct (necessary and sufficient for the LTI error system)',
    },
    {
        'id': 'thm1_proof_f4_zero',
        'item': "Theorem 1 proof: 'the fourth derivative f_u is zero'",
        'equations': (17,),
        'place': 'proof',
        'location': '141',
        'printed': ('since f_u is fourth-order infinitesimal, the fourth derivative f_u is zero, i.e. '
                    "f_u'''' = 0 (four dots)"),
        'kind': 'agrees',
        'check': 'reading',
        'note': ("Here four dots mean the 4th derivative (the words say 'fourth'), unlike E_c in (17)-(18). "
                 'Validity of the hypothesis: theorem1_hypothesis.'),
        'found_by': ('A',),
        'reading': 'fourth derivative, as stated in words',
    },
    {
        'id': 'eq17',
        'item': 'eq (17)',
        'equations': (17,),
        'place': 'proof',
        'location': '143',
        'printed': "E_c'''' = A_c E_c'''' + B f_u'''' = A_c E_c'''' (four dots on every term)",
        'kind': 'extraction',
        'check': 'reading',
        'note': ('Read literally with four dots everywhere the equation would be wrong; with three dots on '
                 'E_c on the right it is exactly what differentiating (13) three times gives. The same '
                 'extraction writes third derivatives with four dots elsewhere (eq 34), so this is very '
                 'likely an extraction artefact; the typeset PDF decides.'),
        'found_by': ('A', 'B'),
        'reading': ("E_c^(4) = A_c E_c''' + B f_u^(4) = A_c E_c''' (three derivatives of E_c' = A_c E_c + B "
                    "f_u')"),
        'decides': ("the typeset PDF: E_c''' (three dots) on the right-hand side of (17) reads as three "
                    'derivatives of (13) and agrees; four dots on every term, as extracted, would be false'),
    },
    {
        'id': 'eq18',
        'item': 'eq (18)',
        'equations': (18,),
        'place': 'proof',
        'location': '147',
        'printed': "lim E_c'''' = lim[e_c'''', e_c4''''] = lim[e_c4, e_c4', e_c4'', e_c4''''] = 0",
        'kind': 'extraction',
        'check': 'reading',
        'note': ("From (11), e_c1''' = e_c4, e_c2''' = e_c4', e_c3''' = e_c4''; with third derivatives the "
                 "chain is right, with literal fourth derivatives the first component would be e_c4'. "
                 "Middle bracket garbled. Typeset PDF decides; the logic (A_c Hurwitz => E_c''' -> 0 => "
                 'e_c4 -> 0) is sound.'),
        'found_by': ('A', 'B'),
        'reading': ("lim E_c''' = lim[e_c1''', e_c2''', e_c3''', e_c4'''] = lim[e_c4, e_c4', e_c4'', "
                    "e_c4'''] = 0"),
        'decides': ("the typeset PDF: third derivatives E_c''' = [e_c1''', e_c2''', e_c3''', e_c4'''] = "
                    "[e_c4, e_c4', e_c4'', e_c4'''] agree; literal fourth derivatives would make the first "
                    "component e_c4'"),
    },
    {
        'id': 'eq19',
        'item': 'eq (19)',
        'equations': (19,),
        'place': 'proof',
        'location': '151',
        'printed': 'lim_{t->inf} e_c4 = 0',
        'kind': 'agrees',
        'check': 'symbolic',
        'note': ('Equivalently e_c4/f_u = s^4/p(s) has four zeros at s = 0: zero steady-state error for '
                 't^k, k <= 3.'),
        'found_by': ('A', 'B'),
    },
    {
        'id': 'intro_cfo_type_iii',
        'item': "Introduction: 'the CFO becomes a Type-III system'",
        'equations': (13, 16),
        'place': 'introduction',
        'location': '25, 29',
        'printed': ('CFO is a Type-III system: zero steady-state error for constant, slope and acceleration '
                    'disturbances'),
        'kind': 'conservative',
        'check': 'symbolic',
        'note': ('sympy (observer.py): last entry of s (sI - A_c)^-1 B = s^4/p(s). The capability claimed '
                 '(constant, ramp, parabola with zero error) is true; the structure gives one order more, '
                 "which is exactly Theorem 1's own hypothesis f_u^(4) = 0."),
        'found_by': ('A', 'B'),
    },
    {
        'id': 'intro_eso_type_i',
        'item': 'Introduction: ESO equivalent to a Type-I system',
        'equations': (),
        'place': 'introduction',
        'location': '21',
        'printed': 'ESO equivalent to a Type-I tracking system; zero error only for constant disturbances',
        'kind': 'agrees',
        'check': 'symbolic',
        'note': 'observer.py.',
        'found_by': ('A', 'B'),
    },
    {
        'id': 'intro_noise_claim',
        'item': "Introduction / Section 4: ESO gains amplify noise, the CFO's smaller gain helps",
        'equations': (9,),
        'place': 'introduction',
        'location': '25, 300',
        'printed': ('increasing ESO gains amplifies noise (peaking); implied: the CFO, whose maximum gain '
                    'is smaller, is better in this respect'),
        'kind': 'remark',
        'check': 'symbolic',
        'note': ('noise.py: CFO 1.8225e9 s^3 (s+360)/((s+450)^2(s+1800)^2), ESO 6.561e11 '
                 's^3/((s+450)^2(s+1800)^2). A smaller largest gain does not mean less noise amplification; '
                 'the comparison of gains that multiply signals of different units says little. Unsupported '
                 'implication.'),
        'found_by': ('A', 'B'),
    },
    {
        'id': 'remark1_placement',
        'item': "Remark 1: '(15) is a little harsh'; pole placement ensures stability",
        'equations': (15, 20, 22),
        'place': 'section3',
        'location': '157, 169',
        'printed': ('condition (15) harsh for tuning; pole assignment makes the search easy and ensures '
                    'stability'),
        'kind': 'agrees',
        'check': 'symbolic',
        'note': 'Poles at -omega, -4 omega are stable by construction (observer.py).',
        'found_by': ('A', 'B'),
    },
    {
        'id': 'eq20_placement',
        'item': 'eq (20)',
        'equations': (20,),
        'place': 'equation',
        'location': '159',
        'printed': ('(s + omega)^2 (s + 4 omega)^2 = s^4 + 10 omega s^3 + 33 omega^2 s^2 + 40 omega^3 s + '
                    '16 omega^4'),
        'kind': 'agrees',
        'check': 'symbolic',
        'note': 'sympy expand.',
        'found_by': ('A', 'B'),
    },
    {
        'id': 'eq21_coefficients',
        'item': 'eq (21)',
        'equations': (21,),
        'place': 'equation',
        'location': '163',
        'printed': ('l1 = 10 omega, l2 + lambda l1 = 33 omega^2, l3 + lambda l2 = 40 omega^3, lambda l3 = '
                    '16 omega^4'),
        'kind': 'agrees',
        'check': 'symbolic',
        'note': '',
        'found_by': ('A', 'B'),
    },
    {
        'id': 'eq22_solution',
        'item': 'eq (22)',
        'equations': (22,),
        'place': 'equation',
        'location': '167',
        'printed': "'One solution': l1 = 10 omega, l2 = 25 omega^2, l3 = 20 omega^3, lambda = 4 omega/5",
        'kind': 'agrees',
        'check': 'symbolic',
        'note': ('With lambda = mu omega: 10 mu^3 - 33 mu^2 + 40 mu - 16 = (5 mu - 4)(2 mu^2 - 5 mu + 4), '
                 "discriminant of the quadratic 25 - 32 < 0; sympy solve returns only (22). 'One solution' "
                 'is true (understated).'),
        'found_by': ('A', 'B'),
    },
    {
        'id': 'eq23',
        'item': 'eq (23)',
        'equations': (23,),
        'place': 'equation',
        'location': '177',
        'printed': 'e1 = x1 - x_d, e2 = x2 - x_2d, e3 = x3 - x_3d',
        'kind': 'agrees',
        'check': 'symbolic',
        'note': 'Definition.',
        'found_by': ('A', 'B'),
    },
    {
        'id': 'eq24',
        'item': 'eq (24)',
        'equations': (24,),
        'place': 'equation',
        'location': '183',
        'printed': 'V1 = e1^2/2',
        'kind': 'agrees',
        'check': 'symbolic',
        'note': 'Definition.',
        'found_by': ('A', 'B'),
    },
    {
        'id': 'eq25',
        'item': 'eq (25)',
        'equations': (25,),
        'place': 'equation',
        'location': '187',
        'printed': "V1' = e1(e2 + x_2d - x_d')",
        'kind': 'agrees',
        'check': 'symbolic',
        'note': 'x2 = e2 + x_2d; sympy difference 0 (bsmc.py).',
        'found_by': ('A', 'B'),
    },
    {
        'id': 'eq26',
        'item': 'eq (26)',
        'equations': (26,),
        'place': 'equation',
        'location': '191',
        'printed': "x_2d = -k1 e1 + x_d'",
        'kind': 'agrees',
        'check': 'symbolic',
        'note': 'Consistent with (27).',
        'found_by': ('A', 'B'),
    },
    {
        'id': 'eq27',
        'item': 'eq (27)',
        'equations': (27,),
        'place': 'equation',
        'location': '195',
        'printed': "V1' = -k1 e1^2 + e1 e2",
        'kind': 'agrees',
        'check': 'symbolic',
        'note': "sympy difference 0; 'if e2 = 0 then V1' <= 0' (line 197) true.",
        'found_by': ('A', 'B'),
    },
    {
        'id': 'eq28',
        'item': 'eq (28)',
        'equations': (28,),
        'place': 'equation',
        'location': '201',
        'printed': 'V2 = V1 + e2^2/2',
        'kind': 'agrees',
        'check': 'symbolic',
        'note': 'Definition.',
        'found_by': ('A', 'B'),
    },
    {
        'id': 'eq29',
        'item': 'eq (29)',
        'equations': (29,),
        'place': 'equation',
        'location': '205',
        'printed': "V2' = -k1 e1^2 + e1 e2 + e2(e3 + x_3d - x_2d')",
        'kind': 'agrees',
        'check': 'symbolic',
        'note': 'sympy difference 0.',
        'found_by': ('A', 'B'),
    },
    {
        'id': 'eq30',
        'item': 'eq (30)',
        'equations': (30,),
        'place': 'equation',
        'location': '209',
        'printed': "x_3d = -k2 e2 - e1 + x_2d'",
        'kind': 'agrees',
        'check': 'symbolic',
        'note': 'Consistent with (31).',
        'found_by': ('A', 'B'),
    },
    {
        'id': 'eq31',
        'item': 'eq (31)',
        'equations': (31,),
        'place': 'equation',
        'location': '213',
        'printed': "V2' = -k1 e1^2 - k2 e2^2 + e2 e3",
        'kind': 'agrees',
        'check': 'symbolic',
        'note': "sympy difference 0; line 215 'if e3 = 0 then V2' <= 0' true.",
        'found_by': ('A', 'B'),
    },
    {
        'id': 'eq32',
        'item': 'eq (32)',
        'equations': (32,),
        'place': 'equation',
        'location': '219',
        'printed': 'S = c1 e1 + c2 e2 + e3',
        'kind': 'agrees',
        'check': 'symbolic',
        'note': 'Definition.',
        'found_by': ('A', 'B'),
    },
    {
        'id': 'eq33_dS',
        'item': 'eq (33)',
        'equations': (33,),
        'place': 'equation',
        'location': '223-225',
        'printed': ("S' = (c1 + c2 k1) x2 + c2 x3 + x4 + X_d + f_k + R2 u, X_d = -(c1 + c2 k1) x_d' - c2 "
                    "x_d'' - x_3d'"),
        'kind': 'agrees',
        'check': 'symbolic',
        'note': ('sympy difference 0 for both lines (bsmc.py). Naming only: X_d contains the states x2, x3 '
                 "through x_3d' (34)."),
        'found_by': ('A', 'B'),
    },
    {
        'id': 'eq34_dx3d',
        'item': 'eq (34)',
        'equations': (34,),
        'place': 'equation',
        'location': '227',
        'printed': ("x_3d' = -(k1 k2 + 1) x2 - (k1 + k2) x3 + (k1 k2 + 1) x_d' + (k1 + k2) x_d'' + "
                    '\\ddot{\\ddot{x}}_d'),
        'kind': 'extraction',
        'check': 'symbolic',
        'note': ("All terms agree (sympy, bsmc.py) when the last term is x_d'''; read literally as a 4th "
                 "derivative the difference is x_d''' - x_d''''. The extraction writes third derivatives "
                 'with four dots (eqs 17-18), so this is an extraction artefact; the typeset PDF decides '
                 '(three dots = agrees).'),
        'found_by': ('A', 'B'),
        'decides': ("the typeset PDF: three dots on the last term (x_d''') agree with the derivation; four "
                    "dots, as extracted, differ by x_d''' - x_d''''"),
    },
    {
        'id': 'eq35_V3',
        'item': 'eq (35)',
        'equations': (35,),
        'place': 'equation',
        'location': '231',
        'printed': 'V3 = S^2/2 + V2',
        'kind': 'agrees',
        'check': 'symbolic',
        'note': 'Positive definite in (e1, e2, S).',
        'found_by': ('A', 'B'),
    },
    {
        'id': 'eq36_dV3',
        'item': 'eq (36)',
        'equations': (36,),
        'place': 'equation',
        'location': '235',
        'printed': ("V3' = -k1 e1^2 - (k2 + c2) e2^2 + e2 S - c1 e1 e2 + S[(c1 + c2 k1) x2 + c2 x3 + x4 + "
                    'X_d + f_k + R2 u]'),
        'kind': 'agrees',
        'check': 'symbolic',
        'note': 'e2 e3 = e2(S - c1 e1 - c2 e2); sympy difference 0 (bsmc.py).',
        'found_by': ('A', 'B'),
    },
    {
        'id': 'eq37_control_law',
        'item': 'eq (37)',
        'equations': (37,),
        'place': 'equation',
        'location': '239-241',
        'printed': 'u = -(1/R2)[(c1 + c2 k1) x2 + c2 x3 + xhat4 + X_d + f_k + k3 S]',
        'kind': 'agrees',
        'check': 'symbolic',
        'note': ("sympy: S'|_(37) - (x4 - xhat4 - k3 S) = 0. No switching term: the 'sliding mode' law is a "
                 'continuous law linear in S.'),
        'found_by': ('A', 'B'),
    },
    {
        'id': 'eq37_R2_dependence',
        'item': 'eq (37): R2 used as a constant divisor',
        'equations': (5, 37),
        'place': 'equation',
        'location': '239 with 66-68',
        'printed': 'R2 used as a (constant) divisor in u',
        'kind': 'remark',
        'check': 'reading',
        'note': ('Hidden assumption: either R2 is evaluated on line with measured P_L (then (37) is '
                 'implicit in sign u, solvable because R2 > 0: sign u = -sign of the bracket), or a '
                 'constant nominal R2 (e.g. at P_L = 0) is used and the mismatch (factor 0.706-1.226 in '
                 'Case 2) goes into Delta R2 u, hence into f_u, coupling observer and controller. The paper '
                 'does not say which; R2 > 0 (|P_L| < P_s) is also unstated.'),
        'found_by': ('A', 'B'),
        'reading': 'R2 = R2(P_L, sign u)',
    },
    {
        'id': 'theorem2_gain_conditions',
        'item': 'Theorem 2: gain conditions',
        'equations': (38, 42, 44),
        'place': 'theorem',
        'location': '245, 275',
        'printed': 'k1 > c1/2 > 0, k2 > (c1 + 1)/2 > 0, k3 > 1/2',
        'kind': 'conservative',
        'check': 'symbolic',
        'note': ("Ordinary Lyapunov/Young conservatism (bsmc.py char poly). '(c1+1)/2 > 0' is redundant "
                 'given c1 > 0.'),
        'found_by': ('A', 'B'),
    },
    {
        'id': 'theorem2_exponential_stability',
        'item': ("Theorem 2: 'the closed-loop system is exponentially stable, tracking errors converge to "
                 "the origin'"),
        'equations': (38, 39, 40, 45),
        'place': 'theorem',
        'location': '245',
        'printed': 'closed loop (CFO + BSMC) exponentially stable; tracking errors converge to the origin',
        'kind': 'remark',
        'check': 'reading',
        'note': ('V3 contains no observer error; there is no composite Lyapunov function for (E_c, e1, e2, '
                 'S); the coupling through f_u(x, u) is ignored; exponential decay of e_c4 is not shown; '
                 "|P_L| < P_s (R2 > 0) is not stated. A cascade/ISS argument (S' = -k3 S + e_c4 is a stable "
                 'linear filter of e_c4) would rescue asymptotic, and with exponentially decaying e_c4 '
                 "exponential, convergence. Table 2's nonzero errors are consistent with a residual set."),
        'found_by': ('A', 'B'),
        'reading': ('shown only for the limit system with e_c4 = 0, under f_u^(4) = 0 for a closed-loop '
                    'f_u; not valid for the simulated sinusoidal f_u (ultimately bounded, tiny bound)'),
    },
    {
        'id': 'eq38_dV3_after_u',
        'item': 'eq (38)',
        'equations': (38,),
        'place': 'proof',
        'location': '249',
        'printed': "V3' = -k1 e1^2 - k2 e2^2 - k3 S^2 + e_c4 S + e2 S - c1 e1 e2",
        'kind': 'conservative',
        'check': 'symbolic',
        'note': ('Substituting (37) into (36): true - printed = -c2 e2^2 (sympy, bsmc.py; c2 = 2000). The '
                 "printed right-hand side is an upper bound of the true V3' (c2 > 0), so every later step "
                 "stays valid; only the k2 condition of Theorem 2 becomes stricter than needed. The '=' "
                 "should be '<='."),
        'found_by': ('A', 'B'),
    },
    {
        'id': 'eq39_lim_ec4',
        'item': 'eq (39)',
        'equations': (39,),
        'place': 'proof',
        'location': '253',
        'printed': "lim e_c4 = 0 'according to Theorem 1'",
        'kind': 'remark',
        'check': 'reading',
        'note': ('f_u depends on x2, x3 and u (u depends on xhat4): Theorem 1 is applied as if f_u were '
                 'external (separation assumed, not proven). False for the simulated sinusoidal f_u (e_c4 '
                 'only small).'),
        'found_by': ('A', 'B'),
        'reading': ("holds only under Theorem 1's hypotheses (f_u^(4) = 0, correct Routh condition), which "
                    'concern a closed-loop signal'),
    },
    {
        'id': 'eq40_limiting_step',
        'item': "eq (40): 'In the sense of limiting' drop of e_c4 S",
        'equations': (40, 43, 45),
        'place': 'proof',
        'location': '255-257',
        'printed': "'In the sense of limiting, Equation (38) becomes' V3' = ... (without e_c4 S)",
        'kind': 'remark',
        'check': 'reading',
        'note': ("Setting e_c4 = 0 inside V3' and then integrating (43) from t = 0 to get V3(t) <= V3(0) "
                 'e^(-alpha0 t) is not rigorous: the bound holds only for the e_c4 = 0 system. The '
                 'conclusion is salvageable (see theorem2_exponential_stability), the printed step is not a '
                 'proof.'),
        'found_by': ('A', 'B'),
        'reading': "needs a cascade/ISS argument: V3' <= -2 alpha0 V3 + |e_c4||S|",
    },
    {
        'id': 'eq40_abs_bound',
        'item': 'eq (40): absolute-value bound',
        'equations': (40,),
        'place': 'proof',
        'location': '257',
        'printed': '... <= -k1 e1^2 - k2 e2^2 - k3 S^2 + |e2 S| + |c1 e1 e2|',
        'kind': 'agrees',
        'check': 'symbolic',
        'note': '',
        'found_by': ('A', 'B'),
    },
    {
        'id': 'eq41_young',
        'item': 'eq (41)',
        'equations': (41,),
        'place': 'proof',
        'location': '261',
        'printed': '|e2 S| <= e2^2/2 + S^2/2, |c1 e1 e2| <= (c1/2) e1^2 + (c1/2) e2^2',
        'kind': 'agrees',
        'check': 'symbolic',
        'note': 'Residuals (|e2| - |S|)^2/2 >= 0 and c1(|e1| - |e2|)^2/2 >= 0 (bsmc.py).',
        'found_by': ('A', 'B'),
    },
    {
        'id': 'eq42_bound',
        'item': 'eq (42)',
        'equations': (42,),
        'place': 'proof',
        'location': '265',
        'printed': "V3' <= -(k1 - c1/2) e1^2 - (k2 - (c1 + 1)/2) e2^2 - (k3 - 1/2) S^2",
        'kind': 'conservative',
        'check': 'symbolic',
        'note': ("sympy: (40)+(41) give exactly the printed right-hand side. Relative to the true V3' the "
                 'bound is loose: with the term -c2 e2^2 kept the e2 coefficient is k2 + c2 - (c1+1)/2 = '
                 '2089.5 instead of 89.5 at the Section 4 gains, and the exact quadratic form has '
                 'lambda_min = 49.95 vs the printed minimum coefficient 40.'),
        'found_by': ('A', 'B'),
    },
    {
        'id': 'eq43_decay',
        'item': 'eq (43)',
        'equations': (43,),
        'place': 'proof',
        'location': '269',
        'printed': "V3' <= -alpha0 V3",
        'kind': 'conservative',
        'check': 'symbolic',
        'note': ('V3 = (e1^2 + e2^2 + S^2)/2, so -a e1^2 - b e2^2 - c S^2 <= -min(a,b,c)(e1^2 + e2^2 + S^2) '
                 '= -2 min V3 <= -alpha0 V3. Valid as printed (in the e_c4 = 0 limit, see '
                 'eq40_limiting_step).'),
        'found_by': ('A', 'B'),
    },
    {
        'id': 'eq44_alpha0',
        'item': 'eq (44)',
        'equations': (44,),
        'place': 'proof',
        'location': '273',
        'printed': 'alpha0 = min(k1 - c1/2, k2 - (c1 + 1)/2, k3 - 1/2)',
        'kind': 'conservative',
        'check': 'symbolic',
        'note': 'Fairness rule: a valid but loose rate is conservative.',
        'found_by': ('A', 'B'),
    },
    {
        'id': 'eq45_solution',
        'item': 'eq (45)',
        'equations': (45,),
        'place': 'proof',
        'location': '277',
        'printed': 'V3(t) <= V3(0) e^(-alpha0 t)',
        'kind': 'agrees',
        'check': 'symbolic',
        'note': 'Correct consequence of (43), subject to the limiting-step caveat of (40).',
        'found_by': ('A', 'B'),
    },
    {
        'id': 'thm2_proof_conclusion',
        'item': 'Theorem 2 proof: conclusion e_i -> 0, S -> 0',
        'equations': (23, 32, 45),
        'place': 'proof',
        'location': '279',
        'printed': 'e_i (i = 1,2,3) -> 0 and S -> 0',
        'kind': 'agrees',
        'check': 'reading',
        'note': '',
        'found_by': ('A', 'B'),
        'reading': 'true given V3 -> 0 (e3 = S - c1 e1 - c2 e2)',
    },
    {
        'id': 'sec4_simulation_settings',
        'item': 'Section 4: simulation settings (platform, step, duration, initial state, ESO of [47])',
        'equations': (48,),
        'place': 'section4',
        'location': '285-301, 373',
        'printed': ('simulated in MATLAB/SIMULINK; two cases; no step T_s, duration, solver, initial state, '
                    "ESO structure or definition of the 'true' f_u given"),
        'kind': 'remark',
        'check': 'reading',
        'note': ('Eq (48) grows with N (same signal: 31.83 at T_s = 1e-3 vs 318.3 at T_s = 1e-4, '
                 'table2.py), so E_ITAE cannot be interpreted without T_s and duration; the ESO of [47] is '
                 'not specified (e.g. whether it uses measured x2 in f_k), which strongly affects the '
                 'ESO-BSMC row.'),
        'found_by': ('A', 'B'),
        'reading': 'needed to reproduce Table 2 (E_ITAE of (48) scales with the number of samples N)',
    },
    {
        'id': 'sec4_perturbation_attribution',
        'item': "Section 4: 'B and C_t perturbed ... result in Delta R1 and Delta R2'",
        'equations': (5, 6),
        'place': 'section4',
        'location': '287',
        'printed': ('the system parameters B and C_t are assumed to be perturbed, which result in Delta R1 '
                    '= 0.1 R1 sin(pi t) and Delta R2 = 0.1 R2 sin(pi t)'),
        'kind': 'error',
        'check': 'symbolic',
        'note': ('From (5): dR2/dB = dR2/dC_t = dR1/dC_t = 0 (plant.py). A +10 % change of R1 (+3.168e5) '
                 'through B needs B = 1.735e4 N s/m (4.34 x nominal); a -10 % change would need B^2/m^2 = '
                 '-2.99e5 < 0 (impossible). The perturbations are evidently imposed directly on R1 and R2; '
                 'the stated cause is false (results unaffected).'),
        'found_by': ('A', 'B'),
    },
    {
        'id': 'sec4_perturbation_model',
        'item': 'Section 4: Delta R1 = 0.1 R1 sin(pi t), Delta R2 = 0.1 R2 sin(pi t)',
        'equations': (6,),
        'place': 'section4',
        'location': '287',
        'printed': 'Delta R1 = 0.1 R1 sin(pi t), Delta R2 = 0.1 R2 sin(pi t)',
        'kind': 'agrees',
        'check': 'reading',
        'note': ('Makes f_u state/input dependent (Delta R2 u) and gives f_u a sin(pi t) content, see '
                 'theorem1_hypothesis.'),
        'found_by': ('B',),
        'reading': 'well-defined, implementable perturbation model (+/-10 %, period 2 s)',
    },
    {
        'id': 'table1_m',
        'item': 'Table 1: m',
        'equations': (),
        'place': 'table1',
        'location': '291-295',
        'printed': 'm = 30 kg',
        'kind': 'agrees',
        'check': 'numeric',
        'note': 'Unit consistent. Inputs, so no printed result to contradict.',
        'found_by': ('A', 'B'),
    },
    {
        'id': 'table1_Vt',
        'item': 'Table 1: V_t',
        'equations': (),
        'place': 'table1',
        'location': '291-295',
        'printed': 'V_t = 2.398e-5 m^3',
        'kind': 'agrees',
        'check': 'numeric',
        'note': ('With A: 4 beta_e A^2/(V_t m) = 3.1856e6 s^-2 (omega_h = 1785 rad/s). Inputs, so no '
                 'printed result to contradict.'),
        'found_by': ('A', 'B'),
    },
    {
        'id': 'table1_beta_e',
        'item': 'Table 1: beta_e',
        'equations': (),
        'place': 'table1',
        'location': '291-295',
        'printed': 'beta_e = 7e8 Pa',
        'kind': 'agrees',
        'check': 'numeric',
        'note': 'Typical mineral-oil value. Inputs, so no printed result to contradict.',
        'found_by': ('A', 'B'),
    },
    {
        'id': 'table1_A',
        'item': 'Table 1: A',
        'equations': (),
        'place': 'table1',
        'location': '291-295',
        'printed': 'A = 9.047e-4 m^2',
        'kind': 'agrees',
        'check': 'numeric',
        'note': ('~34 mm bore; A P_s = 9047 N covers the Case-2 peak load f_d/A = 4.97 MPa < P_s. Inputs, '
                 'so no printed result to contradict.'),
        'found_by': ('A', 'B'),
    },
    {
        'id': 'table1_kt',
        'item': 'Table 1: k_t',
        'equations': (),
        'place': 'table1',
        'location': '291-295',
        'printed': 'k_t = 1e-8 m^3/s/V/Pa^1/2',
        'kind': 'agrees',
        'check': 'numeric',
        'note': ('Unit consistent with eq (3) (Q_L in m^3/s); R2(P_L = 0) = 1.1135e5. (The symbolic k_t '
                 'formula is dimensionally off: eq3_kt_definition.) Inputs, so no printed result to '
                 'contradict.'),
        'found_by': ('A', 'B'),
    },
    {
        'id': 'table1_Ps',
        'item': 'Table 1: P_s',
        'equations': (),
        'place': 'table1',
        'location': '291-295',
        'printed': 'P_s = 10 MPa',
        'kind': 'agrees',
        'check': 'numeric',
        'note': ('Case-2 need |P_L| <= 0.502 P_s along the reference, so eq (3) stays valid. Inputs, so no '
                 'printed result to contradict.'),
        'found_by': ('A', 'B'),
    },
    {
        'id': 'table1_Ct',
        'item': 'Table 1: C_t',
        'equations': (),
        'place': 'table1',
        'location': '291-295',
        'printed': 'C_t = 3e-12 m^3/s/Pa',
        'kind': 'agrees',
        'check': 'numeric',
        'note': 'Unit consistent; enters only phi. Inputs, so no printed result to contradict.',
        'found_by': ('A', 'B'),
    },
    {
        'id': 'table1_B',
        'item': 'Table 1: B',
        'equations': (),
        'place': 'table1',
        'location': '291-295',
        'printed': 'B = 4e3 N s/m',
        'kind': 'agrees',
        'check': 'numeric',
        'note': ('B^2/m^2 = 1.78e4 = 0.56 % of |R1| (relevant to sec4_perturbation_attribution). Inputs, so '
                 'no printed result to contradict.'),
        'found_by': ('A', 'B'),
    },
    {
        'id': 'sec4_bsmc_gains',
        'item': "Section 4: CFO-BSMC gains and Theorem 2's conditions",
        'equations': (26, 30, 32, 37),
        'place': 'section4',
        'location': '299',
        'printed': 'k1 = 50, k2 = 100, k3 = 200, c1 = 20, c2 = 2000 (by trial and error)',
        'kind': 'agrees',
        'check': 'numeric',
        'note': 'bsmc.py.',
        'found_by': ('A', 'B'),
    },
    {
        'id': 'sec4_cfo_gains',
        'item': 'Section 4: CFO gains at omega = 450',
        'equations': (22,),
        'place': 'section4',
        'location': '299',
        'printed': 'omega = 450; l1 = 4.5e3, l2 = 5.0625e6, l3 = 1.8225e9, lambda = 360',
        'kind': 'agrees',
        'check': 'numeric',
        'note': 'eq (22) at omega = 450.',
        'found_by': ('A', 'B'),
    },
    {
        'id': 'sec4_eso_gains',
        'item': 'Section 4: ESO gains at omega = 450',
        'equations': (20,),
        'place': 'section4',
        'location': '300',
        'printed': ('(s + omega)^2 (s + 4 omega)^2; le1 = 10 omega = 4.5e3, le2 = 33 omega^2 = 6.6825e6, '
                    'le3 = 40 omega^3 = 3.645e9, le4 = 16 omega^4 = 6.561e11'),
        'kind': 'agrees',
        'check': 'numeric',
        'note': 'Same poles as the CFO; same BSMC gains for a fair comparison.',
        'found_by': ('A', 'B'),
    },
    {
        'id': 'sec4_gain_ratio_240',
        'item': "Section 4: 'maximum gain of the ESO is 240 times that of the CFO'",
        'equations': (20, 22),
        'place': 'section4',
        'location': '300',
        'printed': '240',
        'kind': 'error',
        'check': 'numeric',
        'note': ('table2.py/observer.py: 360. 240 would correspond to omega = 300, or to a CFO gain of '
                 '2.734e9. The implied meaning (ESO more noise-sensitive) is also contradicted, see '
                 'intro_noise_claim.'),
        'found_by': ('A', 'B'),
    },
    {
        'id': 'sec4_pid_gains',
        'item': 'Section 4: PID gains',
        'equations': (),
        'place': 'section4',
        'location': '301',
        'printed': 'kp = 550, ki = 1600, kd = 0 (by trial and error; larger gains may cause instability)',
        'kind': 'agrees',
        'check': 'reading',
        'note': 'Not verifiable beyond being a design choice.',
        'found_by': ('A', 'B'),
        'reading': 'as printed (design choice)',
    },
    {
        'id': 'sec4_pid_kd_zero',
        'item': "Section 4: 'PID' with k_d = 0",
        'equations': (),
        'place': 'section4',
        'location': '301',
        'printed': 'PID controller with kd = 0',
        'kind': 'remark',
        'check': 'reading',
        'note': ("With kd = 0 the baseline is PI; calling it PID (and 'compared with PID' in the "
                 'abstract/conclusions) overstates the baseline.'),
        'found_by': ('A', 'B'),
        'reading': 'a PI controller',
    },
    {
        'id': 'sec4_case1_definition',
        'item': 'Section 4.1: Case 1 definition',
        'equations': (),
        'place': 'section4',
        'location': '305',
        'printed': ('x_d = 0.005(1 - e^{-50 t}) m, initial 0, steady state 0.005 m; f_d = 350 sin(pi t) N '
                    "('relatively small')"),
        'kind': 'agrees',
        'check': 'numeric',
        'note': ("x_d'(0) = 0.25 m/s, x_d''(0) = -12.5 m/s^2, x_d'''(0) = 625 m/s^3 (plant.py): a built-in "
                 "initial transient since the plant starts at rest. 350 N is small relative to Case 2's "
                 '4500 N peak.'),
        'found_by': ('A', 'B'),
    },
    {
        'id': 'sec4_case1_figure_claims',
        'item': 'Section 4.1: claims about Figures 3-6',
        'equations': (),
        'place': 'section4',
        'location': '307-309',
        'printed': ('CFO-BSMC best; PID error fluctuates most; CFO more accurate than ESO at the same '
                    'bandwidth; control signals smooth, continuous, bounded'),
        'kind': 'unchecked',
        'check': 'simulation',
        'note': ('Visual content cannot be checked from the text, and Case 1 has no table. Consistent '
                 'evidence: toolkit Case-1 rerun (A) MAE PID 7.2e-5 > ESO 5.0e-6 > CFO 2.7e-6 m; exogenous '
                 'error gain at pi rad/s 1.5e-10 (CFO) vs 1.7e-2 (ESO) (observer.py).'),
        'found_by': ('A', 'B'),
        'why': ('Figures 3-6 are not in the text extraction and Case 1 has no table; a re-simulation under '
                'assumed settings (needs a Case 1 run) can support the claims, not confirm what the figures '
                'show'),
    },
    {
        'id': 'sec4_case2_definition',
        'item': 'Section 4.2: Case 2 definition',
        'equations': (),
        'place': 'section4',
        'location': '333',
        'printed': 'x_d = 0.05 sin(pi t) m; f_d = 1000 + 3500 sin(pi t) N',
        'kind': 'agrees',
        'check': 'numeric',
        'note': 'Peak f_d/A = 4.97 MPa < P_s = 10 MPa: physically feasible.',
        'found_by': ('A', 'B'),
    },
    {
        'id': 'sec4_case2_tracking_ordering',
        'item': ('Section 4.2: Figures 7-8 claims (all three track closely; CFO-BSMC smallest error, then '
                 'ESO-BSMC, PID worst)'),
        'equations': (46, 48),
        'place': 'section4',
        'location': '335',
        'printed': ('the three controllers drive the output close to x_d; CFO-BSMC has the smallest '
                    'tracking error, followed by ESO-BSMC, PID worst; best transient and steady-state '
                    'performance'),
        'kind': 'agrees',
        'check': 'numeric',
        'note': ('The ordering claim is verifiable from the printed Table 2 (numeric), even though the '
                 "figures are not available; PID's MAE is 11 % of the 0.05 m amplitude ('close' is loose "
                 'but qualitative). Toolkit rerun gives the same ordering (4.7e-3 > 7.6e-5 > 1.8e-6 m).'),
        'found_by': ('A',),
    },
    {
        'id': 'sec4_case2_fig9_estimation',
        'item': ("Section 4.2: Figure 9 claim 'ESO presents a phase lag, CFO estimates the disturbance "
                 "accurately'"),
        'equations': (9,),
        'place': 'section4',
        'location': '337',
        'printed': ('ESO presents a phase lag in estimating the disturbance, while the proposed CFO can '
                    'estimate the disturbance accurately'),
        'kind': 'unchecked',
        'check': 'simulation',
        'note': ('The figure cannot be seen. The linear error analysis from the printed gains (observer.py) '
                 "and the toolkit's Case-2 run (relative RMS estimation error CFO 0.087 %, ESO 2.67 %) are "
                 "consistent with the claim, but the true f_u is state-dependent and its 'true' value in "
                 "the paper's simulation is not defined, so only a re-simulation under assumed settings "
                 'could check it.'),
        'found_by': ('A', 'B'),
        'why': ("Figure 9 is not in the extraction and the 'true' lumped disturbance of the paper's "
                'simulation is not defined (f_u depends on the state and the control); a re-simulation can '
                'support, not confirm'),
    },
    {
        'id': 'sec4_case2_fig10_controls',
        'item': "Section 4.2: Figure 10 claim 'smooth, continuous and bounded control signals'",
        'equations': (37,),
        'place': 'section4',
        'location': '337',
        'printed': 'the smooth, continuous and bounded control signals are shown in Figure 10',
        'kind': 'unchecked',
        'check': 'simulation',
        'note': ('Visual claim; the figure is not in the extraction. Toolkit Case-2 run '
                 '(/tmp/auditA/sim2.json): max |u| = 5.90 V (PID), 6.07 V (ESO-BSMC), 5.83 V (CFO-BSMC), so '
                 "the signals are bounded under the toolkit's assumptions, but the paper gives no valve "
                 'limit and smoothness can only be judged from the figure.'),
        'found_by': ('A',),
        'why': 'Figure 10 is not in the extraction; smoothness is visual and the paper gives no valve limit',
    },
    {
        'id': 'sec4_case2_closing_statement',
        'item': 'Section 4.2: closing statement of Case 2',
        'equations': (),
        'place': 'section4',
        'location': '384',
        'printed': ('even with large external disturbances and perturbations the method effectively '
                    'estimates and compensates the lumped disturbance, achieving high-precision tracking of '
                    'the sinusoid'),
        'kind': 'agrees',
        'check': 'numeric',
        'note': 'Qualitative summary consistent with Table 2.',
        'found_by': ('B',),
    },
    {
        'id': 'eq46_mae',
        'item': 'eq (46)',
        'equations': (46,),
        'place': 'equation',
        'location': '363',
        'printed': 'E_MAE = (1/N) sum |e1(i)|',
        'kind': 'agrees',
        'check': 'symbolic',
        'note': '',
        'found_by': ('A', 'B'),
    },
    {
        'id': 'eq47_rmse',
        'item': 'eq (47)',
        'equations': (47,),
        'place': 'equation',
        'location': '367',
        'printed': "E_RMSE = sqrt((1/N) sum (|e1(i)| - E_MAE)^2), called 'Root Mean Square Error'",
        'kind': 'error',
        'check': 'symbolic',
        'note': ('(47) is zero for a constant error of any size, so it is not an RMS error and not an '
                 "accuracy measure. Table 2 was computed with (47) as printed: its 'RMSE' is below the MAE "
                 'for PID (2.540e-3 < 5.448e-3) and ESO-BSMC (1.064e-3 < 1.398e-3), impossible for a true '
                 "RMS (RMS >= MAE). The text's 'root mean square error is improved by 98.75 % and 97.02 %' "
                 'therefore refers to the std of |e|; the implied true-RMS reductions are 99.47 % and 98.19 '
                 '% (table2.py).'),
        'found_by': ('A', 'B'),
    },
    {
        'id': 'eq48_itae',
        'item': 'eq (48)',
        'equations': (48,),
        'place': 'equation',
        'location': '371-373',
        'printed': 'E_ITAE = sum_{i=1}^N i T_s |e1(i)|',
        'kind': 'slip',
        'check': 'numeric',
        'note': ('Missing factor T_s: the printed sum grows with the number of samples (same signal: 31.83 '
                 'at T_s = 1e-3, 318.3 at T_s = 1e-4; integral 0.0318, table2.py). Ranking and percentages '
                 'are unchanged if all controllers use the same T_s, so the comparison stands; absolute '
                 'values need T_s, which is not given.'),
        'found_by': ('A', 'B'),
    },
    {
        'id': 'table2_rmse_below_mae',
        'item': 'Table 2: E_RMSE < E_MAE for PID and ESO-BSMC',
        'equations': (46, 47),
        'place': 'table2',
        'location': '380-381',
        'printed': 'PID 2.53951e-3 < 5.44800e-3; ESO-BSMC 1.06401e-3 < 1.39804e-3',
        'kind': 'remark',
        'check': 'numeric',
        'note': ('(47)/MAE = 0.466 (PID), 0.761 (ESO), 9.59 (CFO); a pure sinusoid gives std/mean of |e| = '
                 "0.483, close to PID's. The column header 'E_RMSE' is therefore a misnomer for these "
                 'values (root cause: eq47_rmse); true-RMS reductions would be 99.47 % (vs PID) and 98.19 % '
                 '(vs ESO).'),
        'found_by': ('A', 'B'),
    },
    {
        'id': 'table2_itae_unit',
        'item': 'Table 2: E_ITAE unit',
        'equations': (48,),
        'place': 'table2',
        'location': '379',
        'printed': 'E_ITAE (m)',
        'kind': 'slip',
        'check': 'reading',
        'note': ('i T_s |e| has units s x m. A wrong unit label; the numbers and the comparison are '
                 'unaffected.'),
        'found_by': ('A', 'B'),
        'reading': 'm s by (48) as printed (m s^2 for the integral ITAE)',
    },
    {
        'id': 'table2_itae_mae_ratios',
        'item': 'Table 2: implied ITAE/MAE ratios',
        'equations': (46, 48),
        'place': 'table2',
        'location': '380-382',
        'printed': 'ITAE/MAE = 5805 s (PID), 8186 s (ESO-BSMC), 1833 s (CFO-BSMC)',
        'kind': 'unchecked',
        'check': 'numeric',
        'note': ("table2.py. With one N for all rows, ESO's |e|-weighted mean time would be 1.41 x PID's; "
                 'that needs a back-loaded ESO error or a front-loaded PID error (e.g. integrator wind-up '
                 "against the 1000 N load) - possible, not provable either way. CFO's low ratio is "
                 'consistent with an initial transient (its (47)/MAE = 9.59 needs max|e| >= 3.07e-4 m). The '
                 'only hard bound, mean time <= duration, cannot be applied because N and the duration are '
                 'not given. Toolkit rerun: ESO/PID ratio 0.93.'),
        'found_by': ('A', 'B'),
        'why': ('ITAE/MAE = N x (|e|-weighted mean time): N, T_s and the duration are not given, so no '
                'bound can be applied to the printed numbers'),
    },
    {
        'id': 'table2_cfo_std_mae_ratio',
        'item': 'Table 2: (47)/MAE for CFO-BSMC',
        'equations': (46, 47),
        'place': 'table2',
        'location': '382',
        'printed': 'E_RMSE/E_MAE = 3.16826e-5/3.30503e-6 = 9.59',
        'kind': 'agrees',
        'check': 'numeric',
        'note': ('Consistent with a short initial transient (toolkit rerun: max|e| 5.5e-4 m, ratio 14). No '
                 'contradiction.'),
        'found_by': ('A', 'B'),
    },
    {
        'id': 'table2_pid_row',
        'item': 'Table 2: PID row values',
        'equations': (46, 47, 48),
        'place': 'table2',
        'location': '380',
        'printed': 'E_MAE 5.44800e-3 m, E_RMSE 2.53951e-3 m, E_ITAE 3.16250e1',
        'kind': 'unchecked',
        'check': 'simulation',
        'note': ("Cannot be confirmed or refuted without the paper's simulation settings; MAE and (47) "
                 'within ~13-17 % of the rerun; ITAE depends on N (eq 48).'),
        'found_by': ('A', 'B'),
        'why': ("T_s, duration, solver and initial state are not given; a re-run under the toolkit's "
                'settings can support, not confirm, the printed values'),
    },
    {
        'id': 'table2_eso_row',
        'item': 'Table 2: ESO-BSMC row values',
        'equations': (46, 47, 48),
        'place': 'table2',
        'location': '381',
        'printed': 'E_MAE 1.39804e-3 m, E_RMSE 1.06401e-3 m, E_ITAE 1.14442e1',
        'kind': 'unchecked',
        'check': 'simulation',
        'note': ('Reruns are 18-50 x smaller in MAE than printed; the value depends on the unspecified ESO '
                 'of [47]. Not decidable from the text, but it is the Table 2 row whose reproduction fails '
                 "most, and it drives the 'vs ESO-BSMC' percentages (toolkit: 97.69 % instead of 99.76 %)."),
        'found_by': ('A', 'B'),
        'why': ('T_s, duration, solver, initial state and the ESO of [47] are not given; a re-run under the '
                "toolkit's settings can support, not confirm, the printed values"),
    },
    {
        'id': 'table2_cfo_row',
        'item': 'Table 2: CFO-BSMC row values',
        'equations': (46, 47, 48),
        'place': 'table2',
        'location': '382',
        'printed': 'E_MAE 3.30503e-6 m, E_RMSE 3.16826e-5 m, E_ITAE 6.0590e-3',
        'kind': 'unchecked',
        'check': 'simulation',
        'note': ('Same order of magnitude as the reruns; exact values depend on unstated settings. '
                 '(6.0590e-3 has 5 significant figures, the others 6 - cosmetic.)'),
        'found_by': ('A', 'B'),
        'why': ("T_s, duration, solver and initial state are not given; a re-run under the toolkit's "
                'settings can support, not confirm, the printed values'),
    },
    {
        'id': 'table2_whole',
        'item': 'Table 2 as a whole: reproducibility',
        'equations': (46, 47, 48),
        'place': 'table2',
        'location': '377-382',
        'printed': 'Comparison results of performance indices under different control methods (Case 2)',
        'kind': 'unchecked',
        'check': 'simulation',
        'note': ('PID and CFO-BSMC rows are plausible under reruns (within a factor ~2); the ESO-BSMC row '
                 'is 1-2 orders worse than a straightforward ESO-BSMC with the stated gains. The arithmetic '
                 "of the text's percentages from the table is a separate matter and agrees (see sec4_* "
                 'items).'),
        'found_by': ('A', 'B'),
        'why': ('the simulation settings behind Table 2 are not given (sec4_simulation_settings); a re-run '
                'reproduces the table only under assumed settings'),
    },
    {
        'id': 'sec4_all_indices_smallest',
        'item': "Section 4.2: 'all the indices of the proposed CFO-BSMC are the smallest'",
        'equations': (46, 47, 48),
        'place': 'section4',
        'location': '375',
        'printed': 'all indices of CFO-BSMC are the smallest among the three controllers',
        'kind': 'agrees',
        'check': 'numeric',
        'note': '',
        'found_by': ('A', 'B'),
    },
    {
        'id': 'sec4_mae_pct_vs_pid',
        'item': 'Section 4.2: E_MAE reduction vs PID, 99.93 %',
        'equations': (46,),
        'place': 'section4',
        'location': '375',
        'printed': '99.93 %',
        'kind': 'slip',
        'check': 'numeric',
        'note': ('Truncated rather than rounded (the other three percentages are rounded correctly); the '
                 'claim stands. (Toolkit rerun: 99.96 %.)'),
        'found_by': ('A', 'B'),
    },
    {
        'id': 'sec4_mae_pct_vs_eso',
        'item': 'Section 4.2: E_MAE reduction vs ESO-BSMC, 99.76 %',
        'equations': (46,),
        'place': 'section4',
        'location': '375',
        'printed': '99.76 %',
        'kind': 'agrees',
        'check': 'numeric',
        'note': ("Follows from Table 2. (That the toolkit's rerun gives 97.69 % is a reproduction issue of "
                 "Table 2's ESO row, table2_eso_row, not an arithmetic one.)"),
        'found_by': ('A', 'B'),
    },
    {
        'id': 'sec4_rmse_pct_vs_pid',
        'item': "Section 4.2: E_RMSE 'improved by' 98.75 % vs PID",
        'equations': (47,),
        'place': 'section4',
        'location': '375',
        'printed': 'the root mean square error E_RMSE is improved by 98.75 %',
        'kind': 'agrees',
        'check': 'numeric',
        'note': ("Follows from Table 2; 'improved' for a reduced error index is acceptable wording. It is a "
                 'reduction of the std-of-|e| index (47), not of an RMS (true-RMS reduction 99.47 %, see '
                 'eq47_rmse).'),
        'found_by': ('A', 'B'),
    },
    {
        'id': 'sec4_rmse_pct_vs_eso',
        'item': "Section 4.2: E_RMSE 'improved by' 97.02 % vs ESO-BSMC",
        'equations': (47,),
        'place': 'section4',
        'location': '375',
        'printed': '97.02 %',
        'kind': 'agrees',
        'check': 'numeric',
        'note': ('Follows from Table 2 (true-RMS reduction 98.19 %; toolkit rerun 65.44 %, a reproduction '
                 'matter).'),
        'found_by': ('A', 'B'),
    },
    {
        'id': 'sec4_mae_increased_wording',
        'item': "Section 4.2: 'the mean absolute error ... is increased by 99.93 % and 99.76 %'",
        'equations': (46,),
        'place': 'section4',
        'location': '375',
        'printed': ('the mean absolute error E_MAE of the proposed CFO-BSMC is increased by 99.93 % and '
                    '99.76 %'),
        'kind': 'error',
        'check': 'numeric',
        'note': ("By Table 2 CFO-BSMC's MAE is 1648 x smaller than PID's and 423 x smaller than ESO-BSMC's; "
                 "'increased by 99.93 %' states the opposite (a near-doubling of the error)."),
        'found_by': ('A', 'B'),
    },
    {
        'id': 'sec4_typo_the_the',
        'item': "Section 4.2: 'and the the root mean square error'",
        'equations': (),
        'place': 'section4',
        'location': '375',
        'printed': 'and the the root mean square error',
        'kind': 'slip',
        'check': 'reading',
        'note': 'Cosmetic duplicated word.',
        'found_by': ('A',),
        'reading': 'and the root mean square error',
    },
    {
        'id': 'sec4_itae_interpretation',
        'item': "Section 4.2: ITAE interpretation ('best robustness against external disturbances')",
        'equations': (48,),
        'place': 'section4',
        'location': '375',
        'printed': ('E_ITAE weights the error by time, represents insensitivity to initial error and '
                    "sensitivity to steady error; smallest E_ITAE => 'the best robustness against external "
                    "disturbances'"),
        'kind': 'remark',
        'check': 'reading',
        'note': ('The time-weighting description is right; the robustness conclusion is an overreach (no '
                 'disturbance-rejection margin or robustness measure is computed). ITAE reductions from '
                 'Table 2 (not printed): 99.98 % vs PID, 99.95 % vs ESO-BSMC.'),
        'found_by': ('A', 'B'),
        'reading': 'ITAE of one nominal scenario measures time-weighted tracking error, not robustness',
    },
    {
        'id': 'abstract_fourth_order_cfo',
        'item': "Abstract / Conclusions: 'fourth-order CFO', lumped disturbance",
        'equations': (6, 9),
        'place': 'abstract',
        'location': '5, 388',
        'printed': ('a fourth-order compensation function observer; uncertainties treated together as a '
                    'lumped disturbance'),
        'kind': 'agrees',
        'check': 'reading',
        'note': 'Same wording in the Conclusions (line 388).',
        'found_by': ('A', 'B'),
        'reading': 'four observer states z1..z4; f_u as in (6)',
    },
    {
        'id': 'abstract_pct_99_93',
        'item': 'Abstract: 99.93 % (vs PID)',
        'equations': (46,),
        'place': 'abstract',
        'location': '5',
        'printed': 'compared with PID ..., the tracking accuracy is improved by 99.93 %',
        'kind': 'slip',
        'check': 'numeric',
        'note': 'Same truncation as sec4_mae_pct_vs_pid; the claim stands.',
        'found_by': ('A', 'B'),
    },
    {
        'id': 'abstract_pct_99_76',
        'item': 'Abstract: 99.76 % (vs ESO-based BSMC)',
        'equations': (46,),
        'place': 'abstract',
        'location': '5',
        'printed': '... and ESO-based BSMC methods ... 99.76 %',
        'kind': 'agrees',
        'check': 'numeric',
        'note': 'Follows from Table 2.',
        'found_by': ('A', 'B'),
    },
    {
        'id': 'abstract_accuracy_wording',
        'item': "Abstract: 'the tracking accuracy is improved by 99.93% and 99.76%'",
        'equations': (46,),
        'place': 'abstract',
        'location': '5',
        'printed': 'the tracking accuracy is improved by 99.93 % and 99.76 %, respectively',
        'kind': 'remark',
        'check': 'numeric',
        'note': ('The numbers are reductions of one error index (MAE) in one scenario (Case 2), stated as '
                 "an 'accuracy improvement'; a 99.93 % increase of accuracy would be a factor 1.9993. Loose "
                 'but common reading; the vs-ESO figure also depends on the unreproduced ESO-BSMC row.'),
        'found_by': ('A', 'B'),
    },
    {
        'id': 'abstract_exponential_convergence',
        'item': ("Abstract / contribution (3): 'rigorously proven ... all tracking error signals converge "
                 "exponentially to the origin'"),
        'equations': (15, 39, 40, 45),
        'place': 'abstract',
        'location': '5, 31',
        'printed': ('stability rigorously proven through Lyapunov theory; all tracking error signals '
                    'converge exponentially to the origin'),
        'kind': 'remark',
        'check': 'reading',
        'note': ("The proof drops e_c4 S 'in the limit' (40), relies on Theorem 1 whose hypothesis f_u^(4) "
                 '= 0 concerns a closed-loop signal and is violated by the simulated disturbances, and '
                 'printed (15) is not sufficient for observer stability. Salvageable via an ISS/cascade '
                 "argument under the hypothesis; 'rigorously' overstates the text."),
        'found_by': ('A', 'B'),
        'reading': 'not established as stated',
    },
    {
        'id': 'intro_pct_99_93',
        'item': 'Introduction, contribution (2): 99.93 % (vs PID)',
        'equations': (46,),
        'place': 'introduction',
        'location': '30',
        'printed': 'the tracking accuracy is increased by 99.93 % (vs conventional PID)',
        'kind': 'slip',
        'check': 'numeric',
        'note': 'Same truncation as in Section 4.',
        'found_by': ('A', 'B'),
    },
    {
        'id': 'intro_pct_99_76',
        'item': 'Introduction, contribution (2): 99.76 % (vs ESO-based BSMC)',
        'equations': (46,),
        'place': 'introduction',
        'location': '30',
        'printed': '99.76 %',
        'kind': 'agrees',
        'check': 'numeric',
        'note': 'Follows from Table 2.',
        'found_by': ('A', 'B'),
    },
    {
        'id': 'intro_accuracy_increased_wording',
        'item': "Introduction, contribution (2): 'the tracking accuracy is increased by 99.93% and 99.76%'",
        'equations': (46,),
        'place': 'introduction',
        'location': '30',
        'printed': 'the tracking accuracy is increased by 99.93 % and 99.76 % respectively',
        'kind': 'remark',
        'check': 'numeric',
        'note': ("Same usage as the abstract's 'improved': an error reduction reported as an accuracy "
                 'increase; single scenario (Case 2) and single index (MAE).'),
        'found_by': ('A', 'B'),
    },
    {
        'id': 'intro_no_phase_lag',
        'item': "Introduction, contribution (2): 'tracks the reference trajectory with no phase lag'",
        'equations': (46,),
        'place': 'introduction',
        'location': '30',
        'printed': ('CFO-BSMC tracks the reference trajectory with no phase lag under large external load '
                    'forces and disturbances'),
        'kind': 'remark',
        'check': 'numeric',
        'note': ("table2.py. Literally 'no phase lag' is not true with a nonzero error, but Table 2 shows "
                 'it is negligible (for comparison the same bound gives 9.8 deg for PID and 2.5 deg for '
                 'ESO-BSMC). A qualitative overstatement, supported in substance.'),
        'found_by': ('A', 'B'),
    },
    {
        'id': 'concl_pct_99_93',
        'item': 'Conclusions: 99.93 % (vs PID)',
        'equations': (46,),
        'place': 'conclusions',
        'location': '388',
        'printed': 'compared with PID ..., the tracking accuracy was improved by 99.93 %',
        'kind': 'slip',
        'check': 'numeric',
        'note': 'Same truncation as in Section 4.',
        'found_by': ('A', 'B'),
    },
    {
        'id': 'concl_pct_99_76',
        'item': 'Conclusions: 99.76 % (vs ESO-based BSMC)',
        'equations': (46,),
        'place': 'conclusions',
        'location': '388',
        'printed': '99.76 %',
        'kind': 'agrees',
        'check': 'numeric',
        'note': 'Follows from Table 2.',
        'found_by': ('A', 'B'),
    },
    {
        'id': 'concl_accuracy_wording',
        'item': "Conclusions: 'the tracking accuracy was improved by 99.93% and 99.76%'",
        'equations': (46,),
        'place': 'conclusions',
        'location': '388',
        'printed': 'the tracking accuracy was improved by 99.93 % and 99.76 % respectively',
        'kind': 'remark',
        'check': 'numeric',
        'note': ('Same as the abstract: one index (MAE), one scenario (Case 2), error reduction stated as '
                 'accuracy improvement; the vs-ESO number rests on the unreproduced ESO-BSMC row.'),
        'found_by': ('A', 'B'),
    },
    {
        'id': 'concl_exponential_convergence',
        'item': "Conclusions: 'stability rigorously proved ... converge exponentially to the origin'",
        'equations': (39, 40, 45),
        'place': 'conclusions',
        'location': '388',
        'printed': ('stability rigorously proved by Lyapunov theory; all tracking errors guaranteed to '
                    'converge exponentially to the origin'),
        'kind': 'remark',
        'check': 'reading',
        'note': 'See theorem2_exponential_stability and abstract_exponential_convergence.',
        'found_by': ('A', 'B'),
        'reading': 'not established as stated',
    },
    {
        'id': 'concl_cfo_accurate_estimate',
        'item': "Conclusions: 'the proposed CFO delivered accurate estimate of the lumped disturbance'",
        'equations': (9,),
        'place': 'conclusions',
        'location': '388',
        'printed': ('simulation results demonstrated that the proposed CFO delivered accurate estimate of '
                    'the lumped disturbance'),
        'kind': 'unchecked',
        'check': 'simulation',
        'note': ('Supporting evidence only: error gain 1.5e-10 at pi rad/s for an exogenous disturbance; '
                 'toolkit Case-2 relative RMS estimation error 0.087 %.'),
        'found_by': ('B',),
        'why': "figure-based (Figures 5 and 9, not in the extraction) and 'accurate' has no stated measure",
    },
    {
        'id': 'naming_typos',
        'item': "Introduction / Conclusions: naming typos ('sliding model', 'CFO-BMSC')",
        'equations': (),
        'place': 'conclusions',
        'location': '15, 21, 25, 27, 30, 279, 388',
        'printed': "'sliding model control', 'CFO-BMSC'",
        'kind': 'slip',
        'check': 'reading',
        'note': ("Cosmetic, no effect. (Also noticed during reconciliation: line 15 'parameter "
                 "permutations' for 'perturbations'.)"),
        'found_by': ('A', 'B'),
        'reading': "'sliding mode control', 'CFO-BSMC'",
    },
)
