<?xml version="1.0" encoding="UTF-8"?>
<!-- Cyclone DDS configuration for all four stages on one compute unit: loopback only,
     no multicast, unicast discovery to 127.0.0.1. The launcher uses this by default
     (unless CYCLONEDDS_URI is already set). -->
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
      <Peers>
        <Peer address="127.0.0.1"/>
      </Peers>
    </Discovery>
  </Domain>
</CycloneDDS>
