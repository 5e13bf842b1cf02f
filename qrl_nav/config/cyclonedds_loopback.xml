<?xml version="1.0" encoding="UTF-8"?>
<!-- SPDX-License-Identifier: Apache-2.0 -->
<!--
  qrl_nav's default Cyclone DDS configuration: loopback only, no multicast.
  Selected by qrl_nav.transport unless CYCLONEDDS_URI is set. Without it Cyclone sends
  multicast on every interface. Unicast discovery pings participant indices 0..Max on
  127.0.0.1, so at most MaxAutoParticipantIndex + 1 processes per domain on this host.
  QRL_NAV_DDS_TAG (empty by default) isolates test runs sharing a domain id.
-->
<CycloneDDS xmlns="https://cdds.io/config">
  <Domain Id="any">
    <General>
      <Interfaces>
        <!-- by address, not name: loopback is "lo" on Linux and "lo0" on macOS -->
        <NetworkInterface address="127.0.0.1"/>
      </Interfaces>
      <AllowMulticast>false</AllowMulticast>
    </General>
    <Discovery>
      <ParticipantIndex>auto</ParticipantIndex>
      <MaxAutoParticipantIndex>31</MaxAutoParticipantIndex>
      <Peers>
        <Peer address="127.0.0.1"/>
      </Peers>
      <!-- Peers notice a killed process after this lease (Cyclone's default is 10 s). -->
      <LeaseDuration>1s</LeaseDuration>
      <Tag>${QRL_NAV_DDS_TAG:-}</Tag>
    </Discovery>
    <Internal>
      <!-- A larger sample (a LaserScan of 10^7 rays is 40 MB) is dropped as it arrives,
           before it is reassembled ("recv: dropping oversize" on stderr): no peer makes
           a node hold more than this per sample. The nodes' largest message, a c_256_256
           weight vector, is 273 kB. transport.MAX_MESSAGE_BYTES is the same figure. -->
      <MaxSampleSize>8MiB</MaxSampleSize>
    </Internal>
  </Domain>
</CycloneDDS>
