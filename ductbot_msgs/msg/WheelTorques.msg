# Left/right motor torque command for a skid-steered platform (REP 103, SI units).
# The left motor drives wheels 1 (front-left) and 4 (rear-left) through a belt, the right motor
# wheels 2 (front-right) and 3 (rear-right). Positive torque drives the platform forward.

std_msgs/Header header   # stamp: time of the odometry sample this command answers; frame_id: base_link

float64 left_nm          # commanded left motor torque after saturation [N*m]
float64 right_nm         # commanded right motor torque after saturation [N*m]
float64 left_requested_nm    # torque the controller asked for before saturation [N*m]
float64 right_requested_nm   # torque the controller asked for before saturation [N*m]
bool left_saturated      # true if left_requested_nm was clipped to the torque limit
bool right_saturated     # true if right_requested_nm was clipped to the torque limit

# Authentication (docs/security.md, "Authenticated commands"). A publisher that holds the run's
# command key numbers and tags each command; a plant or driver that holds the key applies no
# command without a valid tag and a counter above the last one it applied. Without a key both
# stay 0 / empty and the receiver falls back to the one-commander rule by graph state.
uint64 auth_counter      # this command's number from its publisher: 1, 2, 3, ... ; 0 when not signed
uint8[<=32] auth_tag     # HMAC-SHA256 (truncated to its first 16 bytes) over every other field and auth_counter; empty when not signed
