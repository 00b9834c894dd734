# Outcome of one allocation step of the thrust allocator, published alongside
# every ThrustCommand. Wrenches are expressed in the body frame
# (header.frame_id); forces in N, torques in N·m.

uint8 STATUS_OK=0                 # desired wrench achieved within tolerance
uint8 STATUS_SATURATED=1          # some DOF could not be achieved; see unallocated
uint8 STATUS_FALLBACK=2           # primary method failed, a fallback method produced the output
uint8 STATUS_REJECTED_INPUT=3     # last wrench rejected (non-finite, wrong frame, or stale: see stale_count); previous command stands
uint8 STATUS_WATCHDOG=4           # no valid wrench within wrench_timeout: zero thrust commanded
uint8 STATUS_IDLE=5               # started, no wrench received yet: zero thrust commanded
uint8 STATUS_FAILED=6             # allocation failed (allocator error or output refused by the node's check): zero thrust commanded
uint8 STATUS_CURRENT_LIMITED=7    # the thrust is scaled to max_current (total current at the budget); see unallocated
uint8 STATUS_DEAD_BAND=8          # thrusts inside thrusters' dead bands are not produced (0 N); the wrench is missed by them

std_msgs/Header header            # stamp as in the matching ThrustCommand (s, ns); frame_id = body frame
string method                     # configured method: qp | wls | pseudoinverse | svd | walsh
string method_used                # method that produced this output (differs on fallback)
geometry_msgs/Wrench desired      # N, N·m, body frame
geometry_msgs/Wrench achieved     # N, N·m: the full 6-DOF T·f of the commanded thrust
geometry_msgs/Wrench unallocated  # N, N·m: desired - achieved
string[] name                     # thruster names, params-file order (thruster_names)
bool[] saturated                  # per thruster (same order as name): true at a thrust (or rate) limit
bool[] enabled                    # per thruster (same order as name): false if disabled by parameter
uint8 status                      # one of STATUS_*
string status_text                # human-readable reason (free text, no unit)
float64 solve_time_us             # µs, wall time of the allocation call
uint32 iterations                 # count: active-set / interior-point iterations (0 for closed-form methods)
uint64 rejected_count             # count: wrenches rejected since start
uint64 skipped_count              # count: wrenches superseded by a newer one before being processed
uint64 stale_count                # count: wrenches stamped before the last allocated one (reordered or late), not allocated
string[] uncontrollable_dofs      # DOFs the enabled thrusters cannot produce (names as in parameter dofs, e.g. "roll")
uint64 config_generation          # identity of the configuration that produced this output: 0 at start, +1 per accepted parameter change or robot_description
float64 supply_voltage            # V: the voltage the thrust curves are evaluated at (supply_voltage, or the filtered battery_state)
float64[] current                 # A per thruster (same order as name), from its measured curve; 0 without one
float64 total_current             # A: sum of current
float64 max_current               # A: the budget (parameter max_current); 0 = none
float64[] min_thrust              # N per thruster (same order as name): the limits in force at supply_voltage (a measured curve's, narrowed by the parameters)
float64[] max_thrust              # N per thruster
