"""The layout of the compiled search kernel's data: model kinds, parameter slots, array
columns, counters and outcome codes (:mod:`ma2k_bus.search.kernel`). A module of its own,
without numba, so that a model can be built as data without compiling anything."""

# --- model kinds ------------------------------------------------------------------------
#: The original thesis's model: the wrist centre against boxes (mm) and the floor.
WRIST_CENTRE = 0
#: Closed axis-aligned boxes directly in reference units (a planner-independent C-space).
CSPACE_BOXES = 1
#: The whole arm: upper arm, forearm and hand as capsules against padded boxes and the floor.
WHOLE_ARM = 2

# wrist-centre parameters (params[i])
WP_MIN_PIECE, WP_PLANAR = 0, 1
WP_LO, WP_SCALE, WP_OFFSET = 2, 5, 8          # three each: joint origin (rad), rad/unit, DH offset
WP_D, WP_A, WP_ALPHA = 11, 14, 17             # three each: DH d, a, alpha of the first three rows
WP_FLOOR, WP_MM_PER_UNIT = 20, 21
WP_RPU1, WP_RPU2, WP_LEVER3, WP_GROW = 22, 23, 24, 25
WP_SIZE = 26
# whole-arm parameters: the wrist-centre slots above (same meaning; WP_FLOOR is the floor's
# height), then the links and the wrist rows
WA_R_UPPER, WA_R_FORE, WA_R_HAND, WA_PAD = 26, 27, 28, 29   # radii (mm), padding (mm)
WA_HAND_BALL = 30          # radius (mm) of the ball about the wrist centre that holds the hand
WA_TOOL = 31               # tool point beyond frame 6's origin along its z axis (mm)
WA_LO6, WA_SCALE6, WA_OFFSET6 = 32, 35, 38                  # three each, joints 4..6
WA_D6, WA_A6, WA_ALPHA6 = 41, 44, 47                         # three each, DH rows 4..6
WA_L_UPPER, WA_L_FORE, WA_L_HAND = 50, 51, 52  # mm per unit (Chebyshev over six joints) of each link's points
WA_SIZE = 53
# whole-arm link codes (what collides, for the messages)
LINK_NONE, LINK_UPPER, LINK_FORE, LINK_HAND = -1, 0, 1, 2
# C-space boxes parameters
CP_MIN_PIECE, CP_SIZE = 0, 1
HAIR = 1e-9        # the C-space kind's clearance is the Chebyshev distance minus this
FAR = 1e9          # ... and this with no boxes

# --- tree layout ------------------------------------------------------------------------
IX, IY, IZ, PARENT, DEPTH, CHILD, SIB, HEAP, HPOS = range(9)
I_COLS = 9
FH, FCLEAR = 0, 1
FQF, FQH = 2, 3  # row i: the key (f, h) of the node in heap slot i (I[i, HEAP])
F_COLS = 4
OPEN, CLOSED = 1, 0
NO_NODE = -1
# counters C[i]
CN, CGEN, CEXP, CREP, CREDIR, CREV, CHSIZE, CHCOUNT, CFINAL, CROUND_EXP, CROUNDS, CNBLOCKS = range(12)
CCLEARANCES, CCERTIFIED = 12, 13  # successors' clearances computed, successors' motions certified
C_SIZE = 16
# parameters P[i]
(PSTEP, PK1, PK2, PTOL, PRADIUS, PUMAX, PFIXED, PRX, PRY, PRZ, PTX, PTY, PTZ, PAXIS_NORM,
 PTARGET_CLEAR, PCELL, PNB, PDENSE, PMAXN, PK3, PK4G, PMEET, PK5, PBI, PCSIDE, PCK) = range(26)
# the distance to the goal: PGRID the guide grid's spacing in units (0: the straight
# Chebyshev distance, the original's), PGN its points per axis, PGFAR the distance given
# where no grid point around a node is reached (beyond every reached point's), PGOFF the
# grid's distance at the target itself (what the grid adds to a route's length there)
PGRID, PGN, PGFAR, PGOFF = 26, 27, 28, 29
P_SIZE = 30
# loop outcomes; the lockstep loop's sides also end as STOPPED (the peer ended first) and
# FINISHED (meeting "best": the rounds after the first meeting are over)
RUNNING, SOLVED, NO_PATH, NODE_LIMIT, NEED_ROOM, STOPPED, FINISHED = 0, 1, 2, 3, 4, 5, 6

ON_OPP, ON_OCC_OPP, ON_OCC_OWN, OMEET_OWN, OMEET_OPP, OSENT, OPREV = range(7)
# meeting "best" (OMODE 1): the round of the side's first meeting (−1: none yet) and the
# cheapest meeting found so far (own node, opposite node or −2 for the target region, cost)
OMODE, OFIRST, OBEST_OWN, OBEST_OPP, OBEST_COST = 7, 8, 9, 10, 11
ON_OCC_SUP = 12  # super cells (4 x 4 x 4 coarse cells) holding opposite nodes
OCNT_SIZE = 13
# the lockstep loop's control (int64): lag, the rounds after the first meeting in percent
# of the rounds before it (−1: meeting "first"), the next round; per side (LS_SIDE + 3·side): outcome (−1 running), rounds run,
# the round of its last batch
LS_LAG, LS_MROUNDS, LS_ROUND, LS_SIDE = 0, 1, 2, 3
LS_SIZE = 9
LS_HISTORY = 128  # rounds of node counts kept per side: the lag is at most LS_HISTORY // 2
MAX_LAG = LS_HISTORY // 2
