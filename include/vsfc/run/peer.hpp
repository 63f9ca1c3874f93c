#pragma once
// `vsfc plant CASE --listen udp://HOST:PORT`: the simulated arm behind protocol v2, paced by its
// own clock at the position period, with the bridge-side watchdog and fault injection
// (docs/runner.md, docs/protocol.md).
#include <cstdint>
#include <string>

#include "vsfc/case/assemble.hpp"

namespace vsfc {

/// The torque the plant's drives can give on a joint whose robot.tau_max_N_m is infinite (the
/// built-in PUMAs state none): a bridge must know its drives' limits to refuse a command beyond
/// them; two orders above any PUMA joint's peak torque.
constexpr double kPlantDriveLimitDefault_N_m = 1e4;

/// Faults the peer injects. Times are plant time since ENABLE (s); "never" is +inf.
struct PeerFaults {
  double loss = 0;           ///< probability of dropping each STATE sent and COMMAND received
  double burst_at_s = kInf;  ///< drop everything both ways from here ...
  long burst_ticks = 0;      ///< ... for this many position ticks
  double delay_us = 0, jitter_us = 0;  ///< STATE sent this late (+ uniform jitter), us
  double duplicate = 0;                ///< probability of sending a STATE twice
  double corrupt = 0;                  ///< probability of a STATE with a bad CRC
  double wrong_session = 0;            ///< probability of an extra STATE of another session
  double garbage = 0;                  ///< probability of an extra packet of random bytes
  double freeze_sensor_at_s = kInf;    ///< the wrench and its sample counter stop changing
  double nan_at_s = kInf;              ///< a field of the STATE becomes NaN ...
  std::string nan_in = "wrench";       ///< ... this one: wrench, q, qd or tau_applied
  double saturate_at_s = kInf;         ///< the sensor reads its range (measurement.range_N)
  double spike_at_s = kInf;            ///< one sample gets spike_N added on every force axis
  double spike_N = 0;
  double lose_contact_at_s = kInf;   ///< the surface moves 20 mm away
  double stop_at_s = kInf;           ///< the peer stops answering (sends nothing, reads nothing)
  double drop_commands_at_s = kInf;  ///< every COMMAND is lost from here on (its watchdog trips)
  /// A local process that learned the session forges one STATE (the next seq, a 1 kN wrench)
  /// and sends it to the host from another port.
  double spoof_at_s = kInf;
  double seq_jump_at_s = kInf;   ///< one extra copy of a STATE with its seq 1e6 ahead (CRC valid)
  double tick_jump_at_s = kInf;  ///< one STATE whose tick is 1e6 ahead (its seq is right)
  uint64_t seed = 1;
};

struct PeerOptions {
  std::string listen = "udp://127.0.0.1:47000";
  bool realtime = true;  ///< paced by its clock at T_P; false: as fast as the host answers
  double wait_hello_s =
      30;            ///< give up when no HELLO arrives within this, or no ENABLE after it (s)
  double max_s = 0;  ///< stop after this plant time (s); 0: simulate.duration_s + 10 s
  PeerFaults faults;
  bool quiet = false;
  std::string rt = "off";  ///< enforce | warn | off, as vsfc run --rt
  /// strict | soft (apply_profile): the longest watchdog (run.command_valid_ticks) a host may ask
  /// for in its HELLO.
  std::string profile = "strict";
};

struct PeerReport {
  std::string end;  ///< why it ended, in words
  bool watchdog = false;
  bool fault = false;  ///< it rejected a command (FAULT sent, held, disabled)
  long ticks = 0, plant_ticks = 0;
  std::string link;  ///< LinkCounters::text()
  int64_t wake_p50_ns = 0, wake_p99_ns = 0, wake_max_ns = 0;
  long late_commands = 0;   ///< commands that missed the tick they answer
  long missed_slots = 0;    ///< periods skipped because the peer itself was late
  std::string rt_obtained;  ///< what --rt could do
};

/// Serves one session; returns when the host has stopped it, its watchdog has disabled the arm,
/// or nobody came. Throws InputError (bad address, case) and RuntimeFailure (socket, plant).
PeerReport run_peer(const Case& c, const PeerOptions& o);

}  // namespace vsfc
