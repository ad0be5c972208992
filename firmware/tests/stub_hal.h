// Stub HAL for host unit tests: records every step, trigger edge and serial byte.
#pragma once
#include <cstdint>
#include <vector>

#include "../src/hal.h"

struct StubHal : rig::Hal {
  struct Step { uint64_t t_us; bool positive; };
  std::vector<Step> steps;
  std::vector<std::pair<uint64_t, bool>> trigger_edges;
  std::vector<uint8_t> tx;
  bool dir = true, limit = false, estop = false;
  int64_t physical = 0;           // physical position, micro-steps
  int64_t switch_at = -1000000;   // limit switch active when physical <= switch_at
  int32_t adc_offset = 32768;
  double adc_gain_per_step = 0.4;
  uint32_t led = 0;

  void set_direction(bool positive) override { dir = positive; }
  void step_pulse(uint64_t now_us) override {
    steps.push_back({now_us, dir});
    physical += dir ? 1 : -1;
  }
  bool limit_switch() override { return limit || physical <= switch_at; }
  bool estop_input() override { return estop; }
  int32_t probe_adc(uint64_t) override {
    return adc_offset - int32_t(adc_gain_per_step * double(physical));
  }
  // Probe streaming tests: n_probe_channels channels; with adc_time, channel ch reads
  // (now_us / 100 + 1000 * ch) mod 65536, so a sample tells the board time it was taken for.
  uint8_t n_probe_channels = 1;
  bool adc_time = false;
  uint8_t probe_channels() override { return n_probe_channels; }
  int32_t probe_adc_channel(uint8_t ch, uint64_t now_us) override {
    if (adc_time) return int32_t((now_us / 100u + 1000u * ch) & 0xFFFFu);
    return ch == 0 ? probe_adc(now_us) : 0;
  }
  void leds(uint32_t mask) override { led = mask; }
  void trigger_output(bool level, uint64_t now_us) override { trigger_edges.push_back({now_us, level}); }
  void write(const uint8_t* d, size_t n) override { tx.insert(tx.end(), d, d + n); }
};
