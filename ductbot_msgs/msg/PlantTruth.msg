# Simulator ground truth, not available on a real robot (REP 103, SI units).
# Wheel order: 1 front-left, 2 front-right, 3 rear-right, 4 rear-left.

std_msgs/Header header       # stamp: simulation time; frame_id: base_link

float64 v_x_mps              # true forward velocity of the centre of mass, body frame [m/s]
float64 v_y_mps              # true lateral velocity of the centre of mass, body frame [m/s]
float64 omega_radps          # true yaw rate [rad/s]
float64[4] slip_ratio        # longitudinal slip ratio of each wheel (r*w - v)/(r*w), Eq. 9 [1]
float64 icr_x_m              # ICR_x = -v_y/omega, Eq. 8 [m]; NaN when omega is near zero
float64 icr_y_m              # ICR_y = v_x/omega, Eq. 8 [m]; NaN when omega is near zero
float64 left_applied_nm      # torque applied by the left motor after the plant's limit [N*m]
float64 right_applied_nm     # torque applied by the right motor after the plant's limit [N*m]
bool wall_contact            # true if the platform footprint touches a duct wall
