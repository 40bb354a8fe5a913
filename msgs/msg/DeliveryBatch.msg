# Batched lockstep (`--batch`, docs/distributed.md "Fleet scale"): every receiver's
# DeliveryList of one step in one message, published by the acoustic-channel node on
# /formation/acoustic/rx_batch instead of one message per /auvN/acoustic/rx. Each
# vehicle takes the list whose `receiver` is its id; a resend carries only the lists of
# the vehicles still awaited.

# Control step n the lists are for.
uint64 step
# One list per receiver (each as on /auvN/acoustic/rx).
DeliveryList[] lists
