// Framed binary protocol of the rig controller (see firmware/PROTOCOL.md).
// Wire format: COBS(version, type, seq, payload..., crc16_hi, crc16_lo) followed by one 0x00 delimiter.
// CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, no reflection, no xor-out) over version..payload.
#pragma once
#include <cstddef>
#include <cstdint>

namespace rig {

constexpr uint8_t kProtocolVersion = 2;  // 2: ramp segments (13 bytes, 18 per APPEND)
constexpr size_t kMaxPayload = 240;
constexpr size_t kMaxDecoded = kMaxPayload + 5;             // version, type, seq, payload, crc(2)
constexpr size_t kMaxEncoded = kMaxDecoded + kMaxDecoded / 254 + 2;  // COBS overhead + delimiter

uint16_t crc16_ccitt(const uint8_t* data, size_t n, uint16_t crc = 0xFFFF);

// COBS-encodes n bytes into out (capacity >= n + n/254 + 1); returns the encoded length (no delimiter).
size_t cobs_encode(const uint8_t* in, size_t n, uint8_t* out);
// Decodes a COBS block (without delimiter); returns decoded length, or -1 if malformed / too long.
// in and out may be the same buffer (decoding in place: the output never overtakes the input).
int cobs_decode(const uint8_t* in, size_t n, uint8_t* out, size_t cap);

enum class FrameError : uint8_t { None = 0, Cobs = 1, TooShort = 2, Crc = 3, Version = 4, TooLong = 5 };

// A received frame: a view of the decoded bytes (payload points into the buffer they were decoded in,
// valid until that buffer is reused: for FrameReader, the next feed()).
struct Frame {
  uint8_t version = 0;
  uint8_t type = 0;
  uint8_t seq = 0;
  uint8_t len = 0;
  const uint8_t* payload = nullptr;
};

// Checks a decoded frame (version, length, CRC) and fills f (f.payload points into decoded); nothing else.
FrameError parse_decoded(const uint8_t* decoded, size_t n, Frame& f);
// The same with the CRC of decoded[0 .. n-3] already computed (FrameReader adds each byte as it arrives).
FrameError parse_decoded(const uint8_t* decoded, size_t n, Frame& f, uint16_t crc);

// Where write_frame() puts the wire bytes, piece by piece (a serial port, a buffer).
using WriteFn = void (*)(void* ctx, const uint8_t* data, size_t n);

// Writes one complete wire frame (COBS + trailing 0x00) whose payload is a[0..na) followed by
// b[0..nb), streamed through write() with no frame-sized buffer (an 8-bit board's stack is small);
// returns its length, or 0 (nothing written) if na + nb exceeds kMaxPayload.
size_t write_frame(WriteFn write, void* ctx, uint8_t type, uint8_t seq, const uint8_t* a, size_t na,
                   const uint8_t* b = nullptr, size_t nb = 0);

// Builds a complete wire frame (COBS + trailing 0x00) in out; returns its length or 0 if it does not fit.
size_t encode_frame(uint8_t type, uint8_t seq, const uint8_t* payload, size_t len, uint8_t* out,
                    size_t cap);

// Accumulates wire bytes; feed() returns true when a delimiter closed a non-empty block, after which
// error() is None and frame() holds a valid frame, or error() says why the block was rejected.
// Each byte is COBS-decoded and added to the CRC as it arrives, into the reader's own buffer (the decoded
// bytes never overtake the encoded ones): the delimiter costs nothing more, where decoding and checking a
// full frame at once took ~1.8 ms on the Mega and starved its step ring.  frame().payload points into the
// buffer until the next feed().
class FrameReader {
 public:
  // Takes one wire byte; true when it ended a frame (then frame() or error() tells what came).  A byte inside a
  // frame is only stored: COBS decoding and the CRC run once, over the whole frame, at its delimiter (done per
  // byte they cost ~150 CPU cycles a byte on the Mega, a fifth of its time while an APPEND streamed in at 50 kHz).
  bool feed(uint8_t b) {
    if (b == 0) return finish();
    if (n_ < sizeof(buf_)) buf_[n_++] = b;
    else overflow_ = true;
    return false;
  }
  const Frame& frame() const { return frame_; }
  FrameError error() const { return err_; }

 private:
  bool finish();     // the delimiter: decode buf_ in place, check, reset
  uint8_t buf_[kMaxEncoded] = {};
  size_t n_ = 0;     // encoded bytes taken (decoded in place at the delimiter: never longer)
  bool overflow_ = false;
  Frame frame_;  // a view of buf_
  FrameError err_ = FrameError::None;
};

// Little-endian field helpers.
inline void put_u16(uint8_t* p, uint16_t v) { p[0] = uint8_t(v); p[1] = uint8_t(v >> 8); }
inline void put_u32(uint8_t* p, uint32_t v) {
  for (int i = 0; i < 4; ++i) p[i] = uint8_t(v >> (8 * i));
}
inline void put_u64(uint8_t* p, uint64_t v) {
  for (int i = 0; i < 8; ++i) p[i] = uint8_t(v >> (8 * i));
}
inline uint16_t get_u16(const uint8_t* p) { return uint16_t(p[0] | (p[1] << 8)); }
inline uint32_t get_u32(const uint8_t* p) {
  return uint32_t(p[0]) | (uint32_t(p[1]) << 8) | (uint32_t(p[2]) << 16) | (uint32_t(p[3]) << 24);
}
inline int32_t get_i32(const uint8_t* p) { return int32_t(get_u32(p)); }
inline uint64_t get_u64(const uint8_t* p) { return uint64_t(get_u32(p)) | (uint64_t(get_u32(p + 4)) << 32); }

}  // namespace rig
