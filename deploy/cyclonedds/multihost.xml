<?xml version="1.0" encoding="UTF-8"?>
<!-- Cyclone DDS configuration for stages on separate compute units (one stage per unit,
     or several): one named network interface, multicast off, unicast discovery to an
     explicit list of peers. Set per unit (systemd EnvironmentFile, deploy/README.md):
       SAFESCAD_DDS_INTERFACE  the vehicle-network interface of this unit (default eth0)
       SAFESCAD_PEER_MONITOR, _ANALYSE, _PLAN, _EXECUTE, _OPERATOR
                               the addresses of the units (defaults: the 10.77.0.0/24
                               plan of docs/deploy.md; the operator/synthesis unit is the
                               one that publishes controller tables)
     Checked at start-up by safescad-dds-config / the stages (common/dds_config.hpp). -->
<CycloneDDS xmlns="https://cdds.io/config">
  <Domain id="any">
    <General>
      <Interfaces>
        <NetworkInterface name="${SAFESCAD_DDS_INTERFACE:-eth0}"/>
      </Interfaces>
      <AllowMulticast>false</AllowMulticast>
    </General>
    <Discovery>
      <!-- Unicast discovery probes the ports of participant indices 0..Max on every
           peer: one stage plus a few tools per unit. -->
      <ParticipantIndex>auto</ParticipantIndex>
      <MaxAutoParticipantIndex>9</MaxAutoParticipantIndex>
      <!-- Re-announce every second, so a unit that was cut off for longer than the
           participant lease is found again within about a second of the link coming back. -->
      <SPDPInterval>1s</SPDPInterval>
      <Peers>
        <Peer address="${SAFESCAD_PEER_MONITOR:-10.77.0.1}"/>
        <Peer address="${SAFESCAD_PEER_ANALYSE:-10.77.0.2}"/>
        <Peer address="${SAFESCAD_PEER_PLAN:-10.77.0.3}"/>
        <Peer address="${SAFESCAD_PEER_EXECUTE:-10.77.0.4}"/>
        <Peer address="${SAFESCAD_PEER_OPERATOR:-10.77.0.5}"/>
      </Peers>
    </Discovery>
    <!-- Loss recovery tuned for a control loop, as in loopback.xml (docs/failsafe.md):
         heartbeats every 20 ms while data is unacknowledged, never backed off beyond
         200 ms; NACK 10 ms after a heartbeat shows a gap; NACKs repeated every 200 ms. -->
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
