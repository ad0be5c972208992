#include "controller.h"

#include "messages.h"

namespace rig {

namespace {
// Frames go out piece by piece straight into the HAL's serial output (no frame-sized stack buffers).
void to_hal(void* hal, const uint8_t* d, size_t n) { static_cast<Hal*>(hal)->write(d, n); }
}  // namespace

void Controller::send_event(uint8_t type, const uint8_t* payload, size_t n, const uint8_t* more,
                            size_t n_more) {
  write_frame(to_hal, &hal_, type, evt_seq_++, payload, n, more, n_more);
}

void Controller::respond(const Frame& f, uint8_t result, const uint8_t* data, size_t n) {
  if (n + 1 > kMaxPayload) n = kMaxPayload - 1;
  write_frame(to_hal, &hal_, uint8_t(f.type | kResponseBit), f.seq, &result, 1, data, n);
}

void Controller::stop_all() {
  ex_.abort();
  trig_.stop(hal_);
  cal_.abort();
}

void Controller::raise_fault(uint8_t code, uint64_t now_us) {
  stop_all();
  armed_ = false;
  fault_ = code;
  uint8_t p[13];
  p[0] = code;
  put_u32(p + 1, uint32_t(ex_.position()));
  put_u64(p + 5, now_us);
  send_event(kEvtFault, p, sizeof(p));
}

void Controller::on_frame(uint64_t now_us) {
  if (reader_.error() != FrameError::None) {  // rejected and counted, never executed
    ++bad_frames_;
    uint8_t p[5];
    p[0] = uint8_t(reader_.error());
    put_u32(p + 1, bad_frames_);
    send_event(kEvtBadFrame, p, sizeof(p));
    return;
  }
  ++good_frames_;
  last_rx_us_ = now_us;
  service(now_us);  // bring everything up to date before acting on the command
  dispatch(reader_.frame(), now_us);
}

uint64_t Controller::next_due() const {
  uint64_t t = ex_.next_due();
  const uint64_t tt = trig_.next_due(), tc = cal_.next_due();
  if (tt < t) t = tt;
  if (tc < t) t = tc;
  const uint64_t ts = stream_.next_due();
  if (ts < t) t = ts;
  if (watchdog_active() && watchdog_ms_ > 0) {
    const uint64_t wd = last_rx_us_ + watchdog_us_ + 1u;
    if (wd < t) t = wd;
  }
  if (leds_.enabled() && next_led_us_ < t && !hal_.leds_on_timer()) t = next_led_us_;
  return t;
}

void Controller::service(uint64_t now_us) {
  if (hal_.estop_input() && (armed_ || ex_.moving() || trig_.running() || cal_.active()))
    raise_fault(kFaultEstop, now_us);
  if (watchdog_active() && watchdog_ms_ > 0 && now_us > last_rx_us_ + watchdog_us_)
    raise_fault(kFaultWatchdog, now_us);
  // A probe stream nobody listens to ends after the watchdog time without a frame from the host (no fault).
  if (stream_.active() && watchdog_ms_ > 0 && now_us > last_rx_us_ + watchdog_us_) stream_.stop(*this);
  stream_.service(now_us, hal_, *this);
  trig_.service(now_us, hal_);
  for (int guard = 0; guard < 4; ++guard) {  // a calibration dwell can start a jog and vice versa
    // Later rounds through the board's hook where it has one: on its clock, with the camera trigger serviced too
    // (at the Mega's 50 kHz peaks a round refills the step ring for ~2 ms; four rounds on the entry time kept a
    // trigger edge that fell due meanwhile waiting 8 ms, and the next one missed its tick).
    if (guard == 0 || !ex_.call_check_hook()) ex_.service(now_us);
    const ExecEvent e = ex_.take_event();
    if (e == ExecEvent::Fault) {
      raise_fault(ex_.last_fault(), now_us);
    } else if (e == ExecEvent::RunDone) {
      uint8_t p[16];
      put_u32(p, ex_.executed());
      put_u32(p + 4, uint32_t(ex_.position()));
      put_u64(p + 8, ex_.last_step_us());
      send_event(kEvtRunDone, p, sizeof(p));
    } else if (e == ExecEvent::HomeDone) {
      uint8_t p[5] = {kOk};
      put_u32(p + 1, uint32_t(ex_.position()));
      send_event(kEvtHomeDone, p, sizeof(p));
    } else if (e == ExecEvent::JogDone) {
      cal_.on_move_done(ex_.last_step_us(), ex_);
    }
    cal_.service(now_us, ex_, hal_, *this);
    if (ex_.next_due() > now_us || ex_.ring_full()) break;  // nothing due, or a full step ring
  }
  service_leds(now_us);
}

void Controller::service_leds(uint64_t now_us) {
  if (!leds_.enabled() || now_us < next_led_us_ || hal_.leds_on_timer()) return;
  // Every millisecond: count on from the last update (no 64-bit division on an 8-bit core, where four of them cost
  // about 150 µs and delayed steps); divide only to resynchronise after a long pause.
  if (led_synced_ && now_us - next_led_us_ < 8000u) {
    do {
      leds_.tick();
      next_led_us_ += 1000u;
    } while (next_led_us_ <= now_us);
  } else {
    leds_.set(now_us);
    next_led_us_ = (now_us / 1000u + 1u) * 1000u;
    led_synced_ = true;
  }
  hal_.leds(leds_.mask());
}

uint32_t Controller::led_mask_now() {
  hal_.hold_led_timer(true);
  const uint32_t m = leds_.mask();
  hal_.hold_led_timer(false);
  return m;
}

void Controller::set_board_step_ceiling(uint32_t hz) {
  ex_.board_max_step_rate_hz = hz;
  if (hz && ex_.max_step_rate_hz > hz) ex_.max_step_rate_hz = hz;
}

bool Controller::get_config(uint8_t key, int32_t& v) const {
  switch (key) {
    case kCfgMaxStepRateHz: v = int32_t(ex_.max_step_rate_hz); return true;
    case kCfgTravelMinSteps: v = ex_.travel_min; return true;
    case kCfgTravelMaxSteps: v = ex_.travel_max; return true;
    case kCfgWatchdogMs: v = int32_t(watchdog_ms_); return true;
    case kCfgHomingIntervalUs: v = int32_t(ex_.homing_interval_us); return true;
    case kCfgHomingMaxSteps: v = int32_t(ex_.homing_max_steps); return true;
    case kCfgHomingBackoffSteps: v = int32_t(ex_.homing_backoff_steps); return true;
    case kCfgStepsPerMm: v = cal_.steps_per_mm; return true;
    case kCfgCalStepUm: v = cal_.step_um; return true;
    case kCfgCalNUp: v = cal_.n_up; return true;
    case kCfgCalNDown: v = cal_.n_down; return true;
    case kCfgCalNUp2: v = cal_.n_up2; return true;
    case kCfgCalMoveMs: v = cal_.move_ms; return true;
    case kCfgCalDwellMs: v = cal_.dwell_ms; return true;
    case kCfgCalSampleHz: v = cal_.sample_hz; return true;
    case kCfgLedMsBits: v = leds_.ms_bits(); return true;
    case kCfgLedSBits: v = leds_.s_bits(); return true;
    case kCfgTimerClkHz: v = int32_t(timer_clk_hz_); return true;
    case kCfgBoardMaxStepRateHz: v = int32_t(ex_.board_max_step_rate_hz); return true;
    default: return false;
  }
}

uint8_t Controller::set_config(uint8_t key, int32_t v) {
  if (ex_.moving() || cal_.active() || trig_.running()) return kBusy;
  const bool pos = v > 0;
  switch (key) {
    case kCfgMaxStepRateHz:
      if (!pos) return kBadValue;
      if (ex_.board_max_step_rate_hz && uint32_t(v) > ex_.board_max_step_rate_hz) return kRateLimit;
      ex_.max_step_rate_hz = uint32_t(v);
      break;
    case kCfgTravelMinSteps: if (v > ex_.travel_max) return kBadValue; ex_.travel_min = v; break;
    case kCfgTravelMaxSteps: if (v < ex_.travel_min) return kBadValue; ex_.travel_max = v; break;
    case kCfgWatchdogMs:
      if (v < 0) return kBadValue;
      watchdog_ms_ = uint32_t(v);
      watchdog_us_ = uint64_t(watchdog_ms_) * 1000u;
      break;
    case kCfgHomingIntervalUs: if (!pos) return kBadValue; ex_.homing_interval_us = uint32_t(v); break;
    case kCfgHomingMaxSteps: if (!pos) return kBadValue; ex_.homing_max_steps = uint32_t(v); break;
    case kCfgHomingBackoffSteps: if (v < 0) return kBadValue; ex_.homing_backoff_steps = uint32_t(v); break;
    case kCfgStepsPerMm: if (!pos) return kBadValue; cal_.steps_per_mm = v; break;
    case kCfgCalStepUm: if (!pos) return kBadValue; cal_.step_um = v; break;
    case kCfgCalNUp: if (v < 0 || v > 100) return kBadValue; cal_.n_up = v; break;
    case kCfgCalNDown: if (v < 0 || v > 100) return kBadValue; cal_.n_down = v; break;
    case kCfgCalNUp2: if (v < 0 || v > 100) return kBadValue; cal_.n_up2 = v; break;
    case kCfgCalMoveMs: if (!pos) return kBadValue; cal_.move_ms = v; break;
    case kCfgCalDwellMs: if (!pos) return kBadValue; cal_.dwell_ms = v; break;
    case kCfgCalSampleHz: if (!pos || v > 10000) return kBadValue; cal_.sample_hz = v; break;
    case kCfgLedMsBits:
    case kCfgLedSBits: {
      const bool ms = key == kCfgLedMsBits;
      if (v < 0 || v > 32 || (ms && v > LedClock::kMaxMsBits) || v + (ms ? leds_.s_bits() : leds_.ms_bits()) > 32)
        return kBadValue;
      hal_.hold_led_timer(true);
      leds_.configure(ms ? uint8_t(v) : leds_.ms_bits(), ms ? leds_.s_bits() : uint8_t(v));
      hal_.hold_led_timer(false);
      break;
    }
    case kCfgTimerClkHz: if (!pos) return kBadValue; timer_clk_hz_ = uint32_t(v); break;
    default: return kBadValue;
  }
  return kOk;
}

void Controller::dispatch(const Frame& f, uint64_t now_us) {
  const uint8_t* p = f.payload;
  uint8_t out[40] = {};  // the longest response data: STATUS, 39 bytes
  auto need = [&](size_t n) {
    if (f.len == n) return true;
    respond(f, kBadLength);
    return false;
  };
  const bool busy = ex_.moving() || cal_.active();
  switch (f.type) {
    case kHello: {
      if (!need(0)) return;
      out[0] = kProtocolVersion;
      out[1] = kFirmwareMajor;
      out[2] = kFirmwareMinor;
      put_u16(out + 3, uint16_t(Executor::kQueueCapacity));
      put_u32(out + 5, time_scale_milli_);
      respond(f, kOk, out, 9);
      return;
    }
    case kHeartbeat:
      if (!need(0)) return;
      out[0] = uint8_t(ex_.mode());
      out[1] = fault_;
      respond(f, kOk, out, 2);
      return;
    case kStatus: {
      if (!need(0)) return;
      out[0] = uint8_t(ex_.mode());
      out[1] = fault_;
      out[2] = armed_;
      out[3] = ex_.homed();
      out[4] = cal_.active();
      put_u32(out + 5, uint32_t(ex_.position()));
      put_u16(out + 9, uint16_t(ex_.queued()));
      put_u16(out + 11, uint16_t(ex_.queue_free()));
      put_u32(out + 13, ex_.executed());
      put_u32(out + 17, trig_.pulses());
      put_u64(out + 21, now_us);
      put_u32(out + 29, bad_frames_);
      put_u32(out + 33, led_mask_now());
      out[37] = hal_.estop_input();
      out[38] = hal_.limit_switch();
      respond(f, kOk, out, 39);
      return;
    }
    case kSetConfig:
      if (!need(5)) return;
      respond(f, set_config(p[0], get_i32(p + 1)));
      return;
    case kGetConfig: {
      if (!need(1)) return;
      int32_t v = 0;
      if (!get_config(p[0], v)) { respond(f, kBadValue); return; }
      put_u32(out, uint32_t(v));
      respond(f, kOk, out, 4);
      return;
    }
    case kArm:
      if (!need(0)) return;
      if (hal_.estop_input()) { respond(f, kEstopActive); return; }
      if (busy) { respond(f, kBusy); return; }
      armed_ = true;
      fault_ = kFaultNone;
      respond(f, kOk);
      return;
    case kDisarm:
      if (!need(0)) return;
      stop_all();
      armed_ = false;
      respond(f, kOk);
      return;
    case kAppend: {
      const size_t n = f.len >= 1 ? p[0] : 0;
      if (n == 0 || n > kSegmentsPerAppend || f.len != 1u + Segment::kWireBytes * n) {
        respond(f, kBadLength);
        return;
      }
      if (!armed_) { respond(f, kNotArmed); return; }
      if (cal_.active()) { respond(f, kBusy); return; }
      size_t bad = 0;
      const Result r = ex_.append_wire(p + 1, n, &bad);  // read from the frame: no copy on the stack
      put_u16(out, uint16_t(ex_.queue_free()));
      out[2] = r == kOk ? 0xFF : uint8_t(bad);
      respond(f, r, out, 3);
      return;
    }
    case kEnd:
      if (!need(0)) return;
      ex_.mark_end();
      respond(f, kOk);
      return;
    case kClear:
      if (!need(0)) return;
      respond(f, ex_.clear());
      return;
    case kStart: {
      if (!need(0)) return;
      if (!armed_) { respond(f, kNotArmed); return; }
      if (busy) { respond(f, kBusy); return; }
      const uint64_t t0 = now_us + ex_.start_lead_us();  // the run's time base: steps and trigger from t0
      const Result r = ex_.start(t0);
      if (r == kOk && trig_.enable() == Trigger::kWithStart && !trig_.running()) {
        trig_.start(t0);
        hal_.trigger_next(true, t0, trig_.next_fall());  // onto the board's timer before the ring's first fill
      }
      if (r == kOk) ex_.service(now_us);  // a board's step ring gets its first steps now
      put_u64(out, t0);
      respond(f, r, out, 8);
      return;
    }
    case kStop:
      if (!need(0)) return;
      stop_all();
      respond(f, kOk);
      return;
    case kEstop:
      if (!need(0)) return;
      raise_fault(kFaultEstop, now_us);
      respond(f, kOk);
      return;
    case kHome:
      if (!need(0)) return;
      if (!armed_) { respond(f, kNotArmed); return; }
      respond(f, busy ? uint8_t(kBusy) : uint8_t(ex_.home(now_us)));
      return;
    case kTrigger: {
      if (!need(13)) return;
      const Result r = trig_.configure(timer_clk_hz_, get_u32(p), get_u32(p + 4), p[8], get_u32(p + 9));
      if (r == kOk && p[8] == Trigger::kNow) {
        if (!armed_) { trig_.configure(timer_clk_hz_, 0, 0, Trigger::kOff, 0); respond(f, kNotArmed); return; }
        trig_.start(now_us);
      }
      const TriggerTiming& t = trig_.timing();
      put_u16(out, uint16_t(t.psc));
      put_u16(out + 2, uint16_t(t.arr));
      put_u32(out + 4, uint32_t(t.actual_millihz));
      put_u32(out + 8, t.width_ticks);
      respond(f, r, out, 12);
      return;
    }
    case kCalStart: {  // [u8 probe channel: the input the routine samples, 0 when absent] -> u8 points
      if (f.len > 1) { respond(f, kBadLength); return; }
      if (!armed_) { respond(f, kNotArmed); return; }
      const uint8_t ch = f.len == 1 ? p[0] : 0;
      if (ch >= hal_.probe_channels()) { respond(f, kBadValue); return; }
      if (!busy) cal_.channel = ch;
      const Result r = busy ? kBusy : cal_.start(now_us, ex_);
      out[0] = uint8_t(cal_.points());
      respond(f, r, out, 1);
      return;
    }
    case kProbeStream: {  // u16 rate_hz, u8 channel mask, u8 on -> u64 first sample µs, u32 period µs
      if (!need(4)) return;
      if (p[3] == 0) {
        stream_.stop(*this);
        respond(f, kOk);
        return;
      }
      stream_.stop(*this);
      const Result r = stream_.start(now_us, get_u16(p), p[2], hal_.probe_channels());
      put_u64(out, stream_.first_us());
      put_u32(out + 8, stream_.period_us());
      respond(f, r, out, 12);
      return;
    }
    default:
      respond(f, kUnknownCmd);
      return;
  }
}

}  // namespace rig
