# State of the upper-arm brush and the loads it puts on the wheels (paper Eqs. 10-14).
# Wheel order: 1 front-left, 2 front-right, 3 rear-right, 4 rear-left.

std_msgs/Header header       # stamp: simulation time; frame_id: base_link

float64 arm_angle_rad        # upper-arm angle theta [rad]
float64 arm_rate_radps       # upper-arm angular rate d(theta)/dt [rad/s]
float64 normal_force_n       # brush normal force on the duct wall F_s, Eq. 13 [N]
float64 nominal_force_n      # nominal brush pressure F_p, Eq. 14 [N]
float64 arm_period_s         # period of the arm's reciprocating motion 1/f [s]
float64[4] wheel_vertical_load_change_n  # change of each wheel's vertical load from static, Eq. 10 [N]
float64[4] wheel_lateral_load_n          # lateral load on each wheel from the brush, Eq. 11 [N]
float64 lateral_push_n       # total lateral push f_y on the platform (body +y positive) [N]
float64 cm_lateral_offset_m  # W_L: distance from the platform's left side to the centre of mass [m]
