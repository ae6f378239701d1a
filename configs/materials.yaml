# CAVER material library: the elastic and damping constants of the simulator's modal sound synthesis.
#
# Every material maps to one of the paper's six classes (`category`: ceramic, glass, metal, plastic,
# rubber, wood); sub-materials (steel, iron and aluminium) share a class. Units: SI.
#   density          rho, kg/m^3
#   youngs_modulus   E, Pa
#   poisson          nu
#   alpha, beta      Rayleigh damping: a mode at angular frequency w decays as exp(-d t),
#                    d = 0.5 (alpha + beta w^2)   (alpha in 1/s, beta in s)
#   contact_modulus  optional: the indentation modulus E/(1 - nu^2) (Pa) the impact tool meets at the
#                    surface (Hertz contact). Omitted = isotropic, computed from E and nu.
#
# Sources. ceramic, glass, wood, plastic, iron, steel: the table of KleinPAT
# (J.-H. Wang and D. L. James, "KleinPAT: optimal mode conflation for time-domain precomputation of
# acoustic transfer", ACM TOG 38(4), 2019), reused unchanged by NeuralSound (X. Jin et al., ACM TOG 41(4),
# 2022) and other modal-sound research code. Rubber and aluminium: elastic constants from standard
# handbooks; no modal-sound paper publishes their Rayleigh damping, so we chose it (see each entry).
# KleinPAT's polycarbonate (1190, 2.4e+9, 0.37, alpha 0.5, beta 4e-7) is left out: its loss factor
# (~1e-3 at 500 Hz) is ten times below measured values for rigid polymers (~1e-2), so a "plastic" made
# of it would ring longer than glass and steel (T60 3-9 s where the plastic above gives 0.3 s).
# YAML note: write exponents with a sign and a dot (7.2e+10): PyYAML reads `7.2e10` as a string.

materials:
  ceramic:
    category: ceramic
    density: 2700.0
    youngs_modulus: 7.2e+10
    poisson: 0.19
    alpha: 6.0
    beta: 1.0e-7

  glass:
    category: glass
    density: 2600.0
    youngs_modulus: 6.2e+10
    poisson: 0.20
    alpha: 1.0
    beta: 1.0e-7

  wood:
    category: wood
    density: 750.0
    youngs_modulus: 1.1e+10
    poisson: 0.25
    alpha: 60.0
    beta: 2.0e-6
    # E above is along the grain (what bending of a board or bar feels). The tool strikes across the
    # grain, where hardwoods are about ten times softer (E_R/E_L ~ 0.1: USDA Wood Handbook, FPL-GTR-190,
    # table 5-1), so the contact is longer and duller than the bulk modulus would make it.
    contact_modulus: 1.2e+9

  plastic:
    category: plastic
    density: 1070.0
    youngs_modulus: 1.4e+9
    poisson: 0.35
    alpha: 30.0
    beta: 1.0e-6

  iron:
    category: metal
    density: 8000.0
    youngs_modulus: 2.1e+11
    poisson: 0.28
    alpha: 5.0
    beta: 1.0e-7

  steel:
    category: metal
    density: 7850.0
    youngs_modulus: 2.0e+11
    poisson: 0.29
    alpha: 5.0
    beta: 3.0e-8

  aluminium:
    category: metal
    density: 2700.0
    youngs_modulus: 6.9e+10
    poisson: 0.33
    # Chosen: structural aluminium and steel have loss factors of the same order (~1e-4 for the bare
    # metal: L. Cremer, M. Heckl, B. Petersson, "Structure-Borne Sound", 3rd ed., Springer 2005, table of
    # material loss factors), so we reuse KleinPAT's steel pair: the two metals then differ only by
    # stiffness and density (aluminium rings ~2 % lower than a steel part of the same shape, 3x lighter).
    alpha: 5.0
    beta: 3.0e-8

  rubber:
    category: rubber
    density: 1100.0
    youngs_modulus: 1.0e+7
    poisson: 0.49    # nearly incompressible (0.5 exactly makes the bulk modulus infinite)
    # Chosen: the loss factor of a Rayleigh pair is eta(w) = 2 d / w = alpha / w + beta w, smallest at
    # w0 = sqrt(alpha / beta) where eta = 2 sqrt(alpha beta). Filled and natural rubbers have eta of
    # 0.1 to 1 over the audio band (Cremer, Heckl and Petersson, table of loss factors). alpha = 314 /s,
    # beta = 8e-6 s give eta = 0.1 at 1 kHz and eta = 0.2 at 250 Hz and 4 kHz: a rubber mode rings for
    # a few tens of milliseconds at most (T60 ~ 36 ms at 500 Hz, ~9 ms at 2 kHz), the dull thud of
    # rubber, while the long Hertz contact on E ~ 1e7 Pa removes the high frequencies.
    alpha: 314.0
    beta: 8.0e-6
