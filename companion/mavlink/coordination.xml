<?xml version="1.0"?>
<!--
Coordination dialect: the messages the vehicles' GPGP agents exchange over MAVLink 2.

It includes common.xml, so one link carries HEARTBEAT and the rest of the standard set
together with the coordination traffic, and pymavlink (mavgen) loads it when common.xml,
standard.xml and minimal.xml sit in the same folder.

Range of IDs:
  messages: 61200 - 61249 (61200 - 61215 used)
  enums: names start with COORD_
Why this range: message ids 0 - 255 are the MAVLink 1 space; common.xml uses 300 - 10000
and 12900 - 12920; the registered dialect blocks listed in all.xml end at 60099 (uAvionix
10001 - 10999, ArduPilotMega 11000 - 11999, icarous 42000 - 42999, Herelink 50000 - 50099,
ras_a 51000 - 51999, csAirLink 52000 - 52099, reserved 52100 - 52499, marsh 52500 - 52599,
stemstudios 52600 - 52609, next allocations 52610 - 52619 and 54000 - 60000, reserved
53000 - 53999, storm32 60000 - 60049, AVSSUAS 60050 - 60099; test and python_array_test use
17000 - 17158). 61200 - 61249 is outside all of them, so the dialect can be merged with
ardupilotmega.xml (or all.xml) without a clash. The build checks this against the
definitions shipped with the mavlink crate and fails if an id is reused.

Reliable delivery: every message except COORD_ACK carries the sender's link epoch (a random
number chosen when the sender's link starts, so a restarted peer is recognised) and a
sequence number per destination; the destination answers each one with COORD_ACK and the
sender retransmits until acknowledged, a bounded number of times. Messages are addressed
(target_system, target_component); broadcasts are sent as one copy per known peer.

Agent messages: each agent message (one envelope of the GPGP agent: its own sequence
number agent_seq and one message) is one COORD_* message. Those that carry lists
(COORD_TASK_VIEW, COORD_NONLOCAL_REQUEST, COORD_AWARD, COORD_SCHEDULE, COORD_REPLAN) and any message whose
text does not fit its field (COORD_AGENT_JSON) carry the message as a UTF-8 JSON document
split into numbered chunks; chunks of one transfer share the transfer id and are
reassembled by the receiver in any order.

Times ending in _s are seconds on the mission clock (0 = start of the schedule).

Vehicle states: COORD_VEHICLE_STATE is a stream, not part of reliable delivery: it has no
target, link sequence number or acknowledgement and is never retransmitted (a lost state is
replaced by the next one). Each companion in a mission sends its vehicle's state to every
peer at 10 Hz or more (signed like every other frame when the link is signed). A receiver
keeps the newest state of each peer agent with its arrival time; a state not refreshed for
1 s is stale and must not be used to guide a vehicle (the UAV landing on the UGV's deck
holds above it instead).
-->
<mavlink>
  <include>common.xml</include>
  <enums>
    <enum name="COORD_COMMITMENT_KIND">
      <description>Step of the commitment protocol a COORD_COMMITMENT message carries.</description>
      <entry value="0" name="COORD_COMMITMENT_KIND_OFFER">
        <description>The source's agent promises the source method finishes by time_s.</description>
      </entry>
      <entry value="1" name="COORD_COMMITMENT_KIND_ACCEPT">
        <description>The target's agent accepts the offer.</description>
      </entry>
      <entry value="2" name="COORD_COMMITMENT_KIND_MET">
        <description>The source finished; the target may start from time_s.</description>
      </entry>
      <entry value="3" name="COORD_COMMITMENT_KIND_MISSED">
        <description>The promise will not be kept; time_s is the new expected time.</description>
      </entry>
    </enum>
    <enum name="COORD_PROGRESS_STATE">
      <description>Execution state of a method reported by COORD_PROGRESS.</description>
      <entry value="0" name="COORD_PROGRESS_STATE_STARTED">
        <description>The method started at time_s.</description>
      </entry>
      <entry value="1" name="COORD_PROGRESS_STATE_FINISHED">
        <description>The method finished at time_s.</description>
      </entry>
    </enum>
    <enum name="COORD_STAGE">
      <description>Stages of the coordination procedure; agents pass a barrier at the end of each.</description>
      <entry value="0" name="COORD_STAGE_IDLE">
        <description>Not started.</description>
      </entry>
      <entry value="1" name="COORD_STAGE_INIT">
        <description>Goal received, task views exchanged.</description>
      </entry>
      <entry value="2" name="COORD_STAGE_EVALUATE">
        <description>Non-local methods evaluated by their owners.</description>
      </entry>
      <entry value="3" name="COORD_STAGE_RESOLVE">
        <description>Redundant methods resolved by the referee; the alternative is fixed.</description>
      </entry>
      <entry value="4" name="COORD_STAGE_COMMIT">
        <description>Commitments for hard relationships exchanged in rounds until consistent.</description>
      </entry>
      <entry value="5" name="COORD_STAGE_EXECUTE">
        <description>Final schedule fixed; executing.</description>
      </entry>
      <entry value="6" name="COORD_STAGE_DONE">
        <description>Every method of the schedule finished.</description>
      </entry>
      <entry value="7" name="COORD_STAGE_FAILED">
        <description>Aborted or failed.</description>
      </entry>
    </enum>
    <enum name="COORD_ESTIMATE_STATUS">
      <description>Whether an estimate (non-local reply, bid) holds figures.</description>
      <entry value="0" name="COORD_ESTIMATE_STATUS_VALID">
        <description>quality, cost and duration_s are valid.</description>
      </entry>
      <entry value="1" name="COORD_ESTIMATE_STATUS_CANNOT">
        <description>The sender cannot carry the method out (e.g. no path from its current state).</description>
      </entry>
    </enum>
    <enum name="COORD_VEHICLE_STATE_FLAGS" bitmask="true">
      <description>What a COORD_VEHICLE_STATE knows and says about its vehicle.</description>
      <entry value="1" name="COORD_VEHICLE_STATE_FLAGS_POSITION_VALID">
        <description>x, y, z hold the vehicle's position; without it the position is unknown and x, y, z are 0.</description>
      </entry>
      <entry value="2" name="COORD_VEHICLE_STATE_FLAGS_VELOCITY_VALID">
        <description>vx, vy, vz hold the vehicle's velocity.</description>
      </entry>
      <entry value="4" name="COORD_VEHICLE_STATE_FLAGS_YAW_VALID">
        <description>yaw holds the vehicle's heading.</description>
      </entry>
      <entry value="8" name="COORD_VEHICLE_STATE_FLAGS_LANDED">
        <description>The autopilot reports the vehicle on the ground (or on the deck it landed on).</description>
      </entry>
      <entry value="16" name="COORD_VEHICLE_STATE_FLAGS_ARMED">
        <description>The vehicle is armed.</description>
      </entry>
      <entry value="32" name="COORD_VEHICLE_STATE_FLAGS_CARRYING">
        <description>The vehicle (the UAV) is carrying another one hanging below it.</description>
      </entry>
      <entry value="64" name="COORD_VEHICLE_STATE_FLAGS_CARRIED">
        <description>The vehicle (the UGV) is being carried by another one.</description>
      </entry>
    </enum>
  </enums>
  <messages>
    <message id="61200" name="COORD_ACK">
      <description>Link-level acknowledgement of one coordination message (identified by its sender's epoch and sequence number).</description>
      <field type="uint8_t" name="target_system">System id of the sender of the acknowledged message.</field>
      <field type="uint8_t" name="target_component">Component id of the sender of the acknowledged message.</field>
      <field type="uint32_t" name="epoch">Link epoch carried by the acknowledged message.</field>
      <field type="uint16_t" name="seq">Sequence number of the acknowledged message.</field>
    </message>
    <message id="61201" name="COORD_HELLO">
      <description>Sent first to each newly discovered peer: the name of the agent behind this system and component.</description>
      <field type="uint8_t" name="target_system">Destination system id.</field>
      <field type="uint8_t" name="target_component">Destination component id.</field>
      <field type="uint32_t" name="epoch">Sender's link epoch.</field>
      <field type="uint16_t" name="seq">Sender's link sequence number for this destination.</field>
      <field type="char[16]" name="agent">Agent name (e.g. uav, ugv).</field>
    </message>
    <message id="61202" name="COORD_GOAL">
      <description>Start coordinating this mission.</description>
      <field type="uint8_t" name="target_system">Destination system id.</field>
      <field type="uint8_t" name="target_component">Destination component id.</field>
      <field type="uint32_t" name="epoch">Sender's link epoch.</field>
      <field type="uint16_t" name="seq">Sender's link sequence number for this destination.</field>
      <field type="uint32_t" name="agent_seq">Agent-level sequence number of the envelope (0 for COORD_AGENT_ACK).</field>
      <field type="uint64_t" name="digest">Digest of the sender's task tree (both sides must have the same tree).</field>
      <field type="char[64]" name="mission">Mission label.</field>
    </message>
    <message id="61203" name="COORD_TASK_VIEW">
      <description>One chunk of the sender's task view: its methods and their direct neighbours.</description>
      <field type="uint8_t" name="target_system">Destination system id.</field>
      <field type="uint8_t" name="target_component">Destination component id.</field>
      <field type="uint32_t" name="epoch">Sender's link epoch.</field>
      <field type="uint16_t" name="seq">Sender's link sequence number for this destination.</field>
      <field type="uint32_t" name="agent_seq">Agent-level sequence number of the envelope (0 for COORD_AGENT_ACK).</field>
      <field type="uint16_t" name="transfer">Transfer id shared by all chunks of one document.</field>
      <field type="uint8_t" name="chunk">Index of this chunk, 0 to chunk_count - 1.</field>
      <field type="uint8_t" name="chunk_count">Number of chunks in the transfer.</field>
      <field type="uint16_t" name="total_len" units="bytes">Length of the whole document.</field>
      <field type="uint8_t" name="chunk_len" units="bytes">Bytes of data used by this chunk.</field>
      <field type="uint8_t[200]" name="data">Chunk bytes (UTF-8 JSON of the agent message).</field>
    </message>
    <message id="61204" name="COORD_SCHEDULE">
      <description>One chunk of the sender's timed schedule.</description>
      <field type="uint8_t" name="target_system">Destination system id.</field>
      <field type="uint8_t" name="target_component">Destination component id.</field>
      <field type="uint32_t" name="epoch">Sender's link epoch.</field>
      <field type="uint16_t" name="seq">Sender's link sequence number for this destination.</field>
      <field type="uint32_t" name="agent_seq">Agent-level sequence number of the envelope (0 for COORD_AGENT_ACK).</field>
      <field type="uint8_t" name="is_final">1 for the final schedule (after commitments), 0 for the initial one.</field>
      <field type="uint16_t" name="transfer">Transfer id shared by all chunks of one document.</field>
      <field type="uint8_t" name="chunk">Index of this chunk, 0 to chunk_count - 1.</field>
      <field type="uint8_t" name="chunk_count">Number of chunks in the transfer.</field>
      <field type="uint16_t" name="total_len" units="bytes">Length of the whole document.</field>
      <field type="uint8_t" name="chunk_len" units="bytes">Bytes of data used by this chunk.</field>
      <field type="uint8_t[200]" name="data">Chunk bytes (UTF-8 JSON of the agent message).</field>
    </message>
    <message id="61205" name="COORD_NONLOCAL_REQUEST">
      <description>One chunk of a request to the owner of some methods for their expected quality, cost and duration.</description>
      <field type="uint8_t" name="target_system">Destination system id.</field>
      <field type="uint8_t" name="target_component">Destination component id.</field>
      <field type="uint32_t" name="epoch">Sender's link epoch.</field>
      <field type="uint16_t" name="seq">Sender's link sequence number for this destination.</field>
      <field type="uint32_t" name="agent_seq">Agent-level sequence number of the envelope (0 for COORD_AGENT_ACK).</field>
      <field type="uint16_t" name="transfer">Transfer id shared by all chunks of one document.</field>
      <field type="uint8_t" name="chunk">Index of this chunk, 0 to chunk_count - 1.</field>
      <field type="uint8_t" name="chunk_count">Number of chunks in the transfer.</field>
      <field type="uint16_t" name="total_len" units="bytes">Length of the whole document.</field>
      <field type="uint8_t" name="chunk_len" units="bytes">Bytes of data used by this chunk.</field>
      <field type="uint8_t[200]" name="data">Chunk bytes (UTF-8 JSON of the agent message).</field>
    </message>
    <message id="61206" name="COORD_NONLOCAL_REPLY">
      <description>The owner's estimate for one requested method, computed from its current state.</description>
      <field type="uint8_t" name="target_system">Destination system id.</field>
      <field type="uint8_t" name="target_component">Destination component id.</field>
      <field type="uint32_t" name="epoch">Sender's link epoch.</field>
      <field type="uint16_t" name="seq">Sender's link sequence number for this destination.</field>
      <field type="uint32_t" name="agent_seq">Agent-level sequence number of the envelope (0 for COORD_AGENT_ACK).</field>
      <field type="char[64]" name="label">Method label.</field>
      <field type="uint8_t" name="status" enum="COORD_ESTIMATE_STATUS">Whether the figures are valid.</field>
      <field type="double" name="quality">Expected quality.</field>
      <field type="double" name="cost">Expected cost (energy units).</field>
      <field type="double" name="duration_s" units="s">Expected duration.</field>
    </message>
    <message id="61207" name="COORD_BID">
      <description>To the referee: the sender can do this redundant method at this estimate.</description>
      <field type="uint8_t" name="target_system">Destination system id.</field>
      <field type="uint8_t" name="target_component">Destination component id.</field>
      <field type="uint32_t" name="epoch">Sender's link epoch.</field>
      <field type="uint16_t" name="seq">Sender's link sequence number for this destination.</field>
      <field type="uint32_t" name="agent_seq">Agent-level sequence number of the envelope (0 for COORD_AGENT_ACK).</field>
      <field type="char[64]" name="label">Method label.</field>
      <field type="uint8_t" name="status" enum="COORD_ESTIMATE_STATUS">Whether the figures are valid.</field>
      <field type="double" name="quality">Expected quality.</field>
      <field type="double" name="cost">Expected cost (energy units).</field>
      <field type="double" name="duration_s" units="s">Expected duration.</field>
    </message>
    <message id="61208" name="COORD_AWARD">
      <description>One chunk of the referee's decision: the chosen alternative and which agent does each redundant method.</description>
      <field type="uint8_t" name="target_system">Destination system id.</field>
      <field type="uint8_t" name="target_component">Destination component id.</field>
      <field type="uint32_t" name="epoch">Sender's link epoch.</field>
      <field type="uint16_t" name="seq">Sender's link sequence number for this destination.</field>
      <field type="uint32_t" name="agent_seq">Agent-level sequence number of the envelope (0 for COORD_AGENT_ACK).</field>
      <field type="uint16_t" name="transfer">Transfer id shared by all chunks of one document.</field>
      <field type="uint8_t" name="chunk">Index of this chunk, 0 to chunk_count - 1.</field>
      <field type="uint8_t" name="chunk_count">Number of chunks in the transfer.</field>
      <field type="uint16_t" name="total_len" units="bytes">Length of the whole document.</field>
      <field type="uint8_t" name="chunk_len" units="bytes">Bytes of data used by this chunk.</field>
      <field type="uint8_t[200]" name="data">Chunk bytes (UTF-8 JSON of the agent message).</field>
    </message>
    <message id="61209" name="COORD_COMMITMENT">
      <description>A commitment about a hard relationship (enables) from method from_label to method to_label.</description>
      <field type="uint8_t" name="target_system">Destination system id.</field>
      <field type="uint8_t" name="target_component">Destination component id.</field>
      <field type="uint32_t" name="epoch">Sender's link epoch.</field>
      <field type="uint16_t" name="seq">Sender's link sequence number for this destination.</field>
      <field type="uint32_t" name="agent_seq">Agent-level sequence number of the envelope (0 for COORD_AGENT_ACK).</field>
      <field type="uint8_t" name="kind" enum="COORD_COMMITMENT_KIND">Protocol step.</field>
      <field type="char[64]" name="from_label">Source method label.</field>
      <field type="char[64]" name="to_label">Target method label.</field>
      <field type="uint32_t" name="round">Commitment round (offers and accepts) or 0.</field>
      <field type="double" name="time_s" units="s">Time the target may start.</field>
    </message>
    <message id="61210" name="COORD_PROGRESS">
      <description>A method of the sender started or finished (communicate results).</description>
      <field type="uint8_t" name="target_system">Destination system id.</field>
      <field type="uint8_t" name="target_component">Destination component id.</field>
      <field type="uint32_t" name="epoch">Sender's link epoch.</field>
      <field type="uint16_t" name="seq">Sender's link sequence number for this destination.</field>
      <field type="uint32_t" name="agent_seq">Agent-level sequence number of the envelope (0 for COORD_AGENT_ACK).</field>
      <field type="char[64]" name="label">Method label.</field>
      <field type="uint8_t" name="state" enum="COORD_PROGRESS_STATE">Started or finished.</field>
      <field type="double" name="time_s" units="s">When.</field>
    </message>
    <message id="61211" name="COORD_ABORT">
      <description>Stop the mission; receivers hold their vehicles.</description>
      <field type="uint8_t" name="target_system">Destination system id.</field>
      <field type="uint8_t" name="target_component">Destination component id.</field>
      <field type="uint32_t" name="epoch">Sender's link epoch.</field>
      <field type="uint16_t" name="seq">Sender's link sequence number for this destination.</field>
      <field type="uint32_t" name="agent_seq">Agent-level sequence number of the envelope (0 for COORD_AGENT_ACK).</field>
      <field type="char[200]" name="reason">Why.</field>
    </message>
    <message id="61212" name="COORD_BARRIER">
      <description>The sender finished a stage; agents enter the next stage once every participant has sent this.</description>
      <field type="uint8_t" name="target_system">Destination system id.</field>
      <field type="uint8_t" name="target_component">Destination component id.</field>
      <field type="uint32_t" name="epoch">Sender's link epoch.</field>
      <field type="uint16_t" name="seq">Sender's link sequence number for this destination.</field>
      <field type="uint32_t" name="agent_seq">Agent-level sequence number of the envelope (0 for COORD_AGENT_ACK).</field>
      <field type="uint8_t" name="stage" enum="COORD_STAGE">Stage finished.</field>
      <field type="uint32_t" name="round">Commitment round for COORD_STAGE_COMMIT, else 0.</field>
      <field type="uint8_t" name="changed">1 if the sender's offers changed in this round.</field>
    </message>
    <message id="61213" name="COORD_AGENT_ACK">
      <description>Agent-level acknowledgement of one envelope (the agent message Ack; agent_seq is 0).</description>
      <field type="uint8_t" name="target_system">Destination system id.</field>
      <field type="uint8_t" name="target_component">Destination component id.</field>
      <field type="uint32_t" name="epoch">Sender's link epoch.</field>
      <field type="uint16_t" name="seq">Sender's link sequence number for this destination.</field>
      <field type="uint32_t" name="agent_seq">Agent-level sequence number of the envelope (0 for COORD_AGENT_ACK).</field>
      <field type="uint32_t" name="acked">Agent-level sequence number acknowledged.</field>
    </message>
    <message id="61214" name="COORD_AGENT_JSON">
      <description>One chunk of an agent message whose text does not fit the fields of its own message kind.</description>
      <field type="uint8_t" name="target_system">Destination system id.</field>
      <field type="uint8_t" name="target_component">Destination component id.</field>
      <field type="uint32_t" name="epoch">Sender's link epoch.</field>
      <field type="uint16_t" name="seq">Sender's link sequence number for this destination.</field>
      <field type="uint32_t" name="agent_seq">Agent-level sequence number of the envelope (0 for COORD_AGENT_ACK).</field>
      <field type="uint16_t" name="transfer">Transfer id shared by all chunks of one document.</field>
      <field type="uint8_t" name="chunk">Index of this chunk, 0 to chunk_count - 1.</field>
      <field type="uint8_t" name="chunk_count">Number of chunks in the transfer.</field>
      <field type="uint16_t" name="total_len" units="bytes">Length of the whole document.</field>
      <field type="uint8_t" name="chunk_len" units="bytes">Bytes of data used by this chunk.</field>
      <field type="uint8_t[200]" name="data">Chunk bytes (UTF-8 JSON of the agent message).</field>
    </message>
    <message id="61215" name="COORD_VEHICLE_STATE">
      <description>The sender's vehicle state, streamed to every peer at 10 Hz or more; unacknowledged and never retransmitted. Positions are in the scenario's world frame (ENU metres: x east, y north, z up, as the companion's telemetry gives them). Stale after 1 s without a newer one.</description>
      <field type="uint32_t" name="epoch">Sender's link epoch (a restarted sender numbers its states from 0 again).</field>
      <field type="uint32_t" name="state_seq">Number of this state in the sender's stream, from 0; a receiver ignores a state not newer than the last one of the same epoch.</field>
      <field type="uint32_t" name="time_boot_ms" units="ms">Sender's vehicle time of the state (its autopilot's time since boot); 0 if unknown.</field>
      <field type="float" name="x" units="m">Position east, world frame.</field>
      <field type="float" name="y" units="m">Position north, world frame.</field>
      <field type="float" name="z" units="m">Position up, world frame (the point the vehicle stands on).</field>
      <field type="float" name="vx" units="m/s">Velocity east.</field>
      <field type="float" name="vy" units="m/s">Velocity north.</field>
      <field type="float" name="vz" units="m/s">Velocity up.</field>
      <field type="float" name="yaw" units="rad">Heading, counter-clockwise from east (ENU), -pi to pi.</field>
      <field type="uint8_t" name="flags" enum="COORD_VEHICLE_STATE_FLAGS" display="bitmask">Validity of the fields and the vehicle's condition.</field>
    </message>
    <message id="61216" name="COORD_REPLAN">
      <description>One chunk of a replanning notice: the sender entered a new replanning epoch (a fault mid-mission); which methods can no longer be done, which agents the sender counts as lost and what they had finished, and why. Every agent replans on what is left of the tree, without the lost agents. The document is the JSON of the agent message Replan, with the fields epoch, excluded (method labels), reason, lost (agent names) and finished (label, agent and time_s of each method the lost agents finished); lost and finished may be absent, meaning none.</description>
      <field type="uint8_t" name="target_system">Destination system id.</field>
      <field type="uint8_t" name="target_component">Destination component id.</field>
      <field type="uint32_t" name="epoch">Sender's link epoch.</field>
      <field type="uint16_t" name="seq">Sender's link sequence number for this destination.</field>
      <field type="uint32_t" name="agent_seq">Agent-level sequence number of the envelope (0 for COORD_AGENT_ACK).</field>
      <field type="uint16_t" name="transfer">Transfer id shared by all chunks of one document.</field>
      <field type="uint8_t" name="chunk">Index of this chunk, 0 to chunk_count - 1.</field>
      <field type="uint8_t" name="chunk_count">Number of chunks in the transfer.</field>
      <field type="uint16_t" name="total_len" units="bytes">Length of the whole document.</field>
      <field type="uint8_t" name="chunk_len" units="bytes">Bytes of data used by this chunk.</field>
      <field type="uint8_t[200]" name="data">Chunk bytes (UTF-8 JSON of the agent message).</field>
    </message>
  </messages>
</mavlink>
