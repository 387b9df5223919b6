# Where and when a simulated defect acts (rollnoise_core/defects.py, docs/defects.md §4).
# One message per event: every impact of a wheel flat (once per revolution), every passage
# of a wheelset over a rail joint, the entry into and the exit from a corrugated span, and
# every wheelset passage over a support fault (a voided sleeper, a missing fastening, the
# start of a stiffness step).

# header.stamp: simulated time of the event's sample (sample_index / fs after the start).
std_msgs/Header header

# Event type.
string TYPE_FLAT_IMPACT=flat_impact
string TYPE_JOINT_PASSAGE=joint_passage
string TYPE_CORRUGATION_ENTRY=corrugation_entry
string TYPE_CORRUGATION_EXIT=corrugation_exit
string TYPE_VOIDED_SLEEPER=voided_sleeper
string TYPE_MISSING_FASTENING=missing_fastening
string TYPE_STIFFNESS_STEP=stiffness_step
string type

# Wheelset that meets the defect (0 = leading).
int32 wheelset

# Engine sample nearest to the event (VibrationChunk.first_sample_index scale), and the
# engine rate [Hz]: sample_index / fs_hz is the time after the start [s] (docs/ROS.md, "Indices").
uint64 sample_index
float64 fs_hz

# Position of the wheelset's centre along the track at that sample [m] (x: direction of
# travel, REP-103).
float64 x_m

# Index of the defect in the scenario's list (a support fault's in support_faults), and its
# parameters as a JSON object in SI units with its "type" (e.g. {"type": "wheel_flat",
# "wheelset": 0, "length_m": 0.04, ...}; {"type": "voided_sleeper", "support": 80, ...}).
int32 defect
string parameters_json
