# What the acoustic channel did over one directed link of the union graph.

uint32 sender
uint32 receiver
# Deliveries so far over this link. Paper channel: one per step on which the link was
# up and had a packet. Modem channel: one per epoch frame that arrived in its cycle.
uint64 delivered
# Paper channel: steps on which a packet was due over the link. Modem channel: frames
# the sender transmitted (one per cycle). sent = delivered + every lost_* below.
uint64 sent
# Paper channel: steps on which the topology in force did not have the link (or the
# sender was absent). Modem channel: 0.
uint64 lost_switched_off
# Modem channel, frames lost by cause (0 with the paper channel):
# farther than max_range;
uint64 lost_range
# the receiver was transmitting during the arrival (half-duplex);
uint64 lost_half_duplex
# another arrival overlapped it at the receiver;
uint64 lost_collision
# it would have ended after its cycle;
uint64 lost_late
# the SNR packet-error model;
uint64 lost_noise
# the Gilbert–Elliott loss chain.
uint64 lost_burst
