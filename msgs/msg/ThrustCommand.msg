# Per-thruster output of the thrust allocator, one entry per thruster in
# params-file order (parameter thruster_names). All arrays have the same length.

std_msgs/Header header      # stamp copied from the WrenchStamped that produced it; frame_id = body frame
string[] name               # thruster names, params-file order (thruster_names)
float64[] thrust            # N, along each thruster's unit direction; 0 for disabled thrusters
float64[] command           # mapped actuator command per thruster (unit in command_unit); equals thrust (N) where no curve is configured
string[] command_unit       # unit of each command entry: "N" (no curve), "rev/s" (quadratic propeller model) or the table's unit e.g. "us"
bool[] saturated            # true where the thruster sits at a thrust (or rate) limit
