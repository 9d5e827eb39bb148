"""The layout of the compiled search kernel's data: model kinds, parameter slots, array
columns, counters and outcome codes (:mod:`ma2k_bus.search.kernel`). A module of its own,
without numba, so that a model can be built as data without compiling anything."""

# --- model kinds ------------------------------------------------------------------------
#: The original thesis's model: the wrist centre against boxes (mm) and the floor.
WRIST_CENTRE = 0
#: Closed axis-aligned boxes directly in reference units (a planner-independent C-space).
CSPACE_BOXES = 1

# wrist-centre parameters (params[i])
WP_MIN_PIECE, WP_PLANAR = 0, 1
WP_LO, WP_SCALE, WP_OFFSET = 2, 5, 8          # three each: joint origin (rad), rad/unit, DH offset
WP_D, WP_A, WP_ALPHA = 11, 14, 17             # three each: DH d, a, alpha of the first three rows
WP_FLOOR, WP_MM_PER_UNIT = 20, 21
WP_RPU1, WP_RPU2, WP_LEVER3, WP_GROW = 22, 23, 24, 25
WP_SIZE = 26
# C-space boxes parameters
CP_MIN_PIECE, CP_SIZE = 0, 1
HAIR = 1e-9        # the C-space kind's clearance is the Chebyshev distance minus this
FAR = 1e9          # ... and this with no boxes

# --- tree layout ------------------------------------------------------------------------
IX, IY, IZ, PARENT, DEPTH, CHILD, SIB, HEAP, HPOS = range(9)
I_COLS = 9
FH, FCLEAR = 0, 1
F_COLS = 2
OPEN, CLOSED = 1, 0
NO_NODE = -1
# counters C[i]
CN, CGEN, CEXP, CREP, CREDIR, CREV, CHSIZE, CHCOUNT, CFINAL, CROUND_EXP, CROUNDS, CNBLOCKS = range(12)
CCLEARANCES, CCERTIFIED = 12, 13  # successors' clearances computed, successors' motions certified
C_SIZE = 16
# parameters P[i]
(PSTEP, PK1, PK2, PTOL, PRADIUS, PUMAX, PFIXED, PRX, PRY, PRZ, PTX, PTY, PTZ, PAXIS_NORM,
 PTARGET_CLEAR, PCELL, PNB, PDENSE, PMAXN, PK3, PK4G, PMEET, PK5, PBI, PCSIDE, PCK) = range(26)
P_SIZE = 26
# loop outcomes
RUNNING, SOLVED, NO_PATH, NODE_LIMIT, NEED_ROOM = 0, 1, 2, 3, 4

ON_OPP, ON_OCC_OPP, ON_OCC_OWN, OMEET_OWN, OMEET_OPP, OSENT, OPREV = range(7)
OCNT_SIZE = 8
