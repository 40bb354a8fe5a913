# How many packets the acoustic channel delivered over one directed link.

uint32 sender
uint32 receiver
# Deliveries so far over this link (one per step on which it was up and had a packet).
uint64 delivered
