# One detection of the reference monitoring algorithm (rollnoise_core/monitoring.py,
# docs/defects.md §5). Fields that do not apply to the type are NaN (or -1).

# header.stamp: time of the detected sample (sample_index / fs of the input stream).
std_msgs/Header header

string TYPE_WHEEL_FLAT=wheel_flat
string TYPE_CORRUGATION=corrugation
string TYPE_VOIDED_SLEEPER=voided_sleeper
string type

# Sample index on the input stream (the WILD channels' or the axle-box channel's own rate),
# and that rate [Hz]: sample_index / fs_hz is the time after the start [s], on the same clock
# as GroundTruthEvent's sample_index / fs_hz (docs/ROS.md, "Indices").
uint64 sample_index
float64 fs_hz

# wheel_flat, voided_sleeper: the axle count at the site (the n-th wheel to pass, from 0; for a
# voided sleeper the last axle of the window decided); corrugation: the wheelset whose axle box
# was measured.
int32 wheelset

# wheel_flat: equivalent flat length [m]; corrugation: amplitude [m]; voided_sleeper: the
# deflection in excess of the neighbours' [m].
float64 severity

# In (0, 1]: 1 - exp(-margin), the margin by which the statistic exceeds its threshold
# relative to the threshold.
float64 confidence

# wheel_flat: peak wheel load [N] (compressive, positive), peak / static load, static load
# [N], equivalent flat length [m], the crib (channel index, in track order).
float64 peak_force_n
float64 dynamic_ratio
float64 static_load_n
float64 flat_length_m
int32 channel

# corrugation: line frequency [Hz], wavelength v / f [m], amplitude [m], prominence over the
# baseline [dB].
float64 frequency_hz
float64 wavelength_m
float64 amplitude_m
float64 prominence_db

# voided_sleeper: the support index (support N at N times the sleeper spacing), the median
# deflection peak of its sensor [m, positive down] and the median of the other sensors' [m]
# (rollnoise_core/voids.py; channel: the sensor, in track order).
int32 support
float64 deflection_m
float64 reference_m
