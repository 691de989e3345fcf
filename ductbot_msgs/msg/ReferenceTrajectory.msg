# The whole time-parameterised reference, published once (reliable, transient-local).

std_msgs/Header header   # stamp: the reference's t = 0 on the plant's clock (sim time 0 in the
                         # simulator); fixed across re-publications; frame_id: odom

string kind              # reference type, e.g. paper_sine, line, duct_path
string spec_yaml         # the reference's parameters as YAML, so any node can rebuild it exactly
float64 sample_period_s  # spacing of the samples below [s]
ReferenceState[] samples # the reference sampled from t = 0; stamps: header.stamp + t
