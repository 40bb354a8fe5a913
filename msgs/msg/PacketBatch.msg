# Batched lockstep (`--batch`, docs/distributed.md "Fleet scale"): the packets of every
# vehicle one auv-node process hosts, in one message on /formation/acoustic/tx_batch
# instead of one message per /auvN/acoustic/tx. Each packet names its sender.

AcousticPacket[] packets
