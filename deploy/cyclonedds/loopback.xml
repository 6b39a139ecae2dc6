<?xml version="1.0" encoding="UTF-8"?>
<!-- Cyclone DDS configuration for all four stages on one compute unit: loopback only,
     no multicast, unicast discovery to 127.0.0.1. The launcher and the tests use this by
     default (unless CYCLONEDDS_URI is already set): it is compiled into the common library
     as safescad::dds::kLoopbackConfig, so this file is the one source. -->
<CycloneDDS xmlns="https://cdds.io/config">
  <Domain id="any">
    <General>
      <Interfaces>
        <NetworkInterface name="lo"/>
      </Interfaces>
      <AllowMulticast>false</AllowMulticast>
    </General>
    <Discovery>
      <ParticipantIndex>auto</ParticipantIndex>
      <MaxAutoParticipantIndex>40</MaxAutoParticipantIndex>
      <!-- Re-announce every second (default: 8 s): a lost announcement costs a second of
           discovery, not eight. -->
      <SPDPInterval>1s</SPDPInterval>
      <Peers>
        <Peer address="127.0.0.1"/>
      </Peers>
    </Discovery>
    <!-- Loss recovery tuned for a control loop (docs/failsafe.md): heartbeats every 20 ms
         while data is unacknowledged and never backed off beyond 200 ms (default 100 ms up
         to 8 s), NACK 10 ms after a heartbeat shows a gap (default 100 ms), and NACKs
         repeated every 200 ms when the writer does not answer. At 50 % packet loss this keeps
         reliable topics from stalling for the planner's 1 s staleness limit; costs nothing
         when nothing is lost (heartbeats are only sent for unacknowledged data). -->
    <Internal>
      <HeartbeatInterval min="5ms" minsched="10ms" max="200ms">20ms</HeartbeatInterval>
      <NackDelay>10ms</NackDelay>
      <AutoReschedNackDelay>200ms</AutoReschedNackDelay>
    </Internal>
    <!-- Receive buffers of 256 KiB (default 1 MiB). Cyclone carves received messages out of
         one such buffer per receive thread and maps a fresh one when it is full, so the
         resident set rises by up to the buffer's size and falls again: with 1 MiB that
         saw-tooth alone exceeded the day's 1 MiB memory budget per stage (docs/failsafe.md
         "The day"). The loop's messages are at most a few KiB. -->
    <Sizing>
      <ReceiveBufferSize>256KiB</ReceiveBufferSize>
    </Sizing>
  </Domain>
</CycloneDDS>
