#include "protocol.h"

#include <cstring>

namespace rig {

uint16_t crc16_ccitt(const uint8_t* data, size_t n, uint16_t crc) {
  // A byte at a time without a table (the polynomial 0x1021 is x^12 + x^5 + 1 past the top bit): the same
  // value as eight shift-and-xor steps, in a quarter of the time on an 8-bit core (a full frame is 245 bytes).
  for (size_t i = 0; i < n; ++i) {
    crc = uint16_t((crc >> 8) | (crc << 8));
    crc = uint16_t(crc ^ data[i]);
    crc = uint16_t(crc ^ ((crc & 0xFF) >> 4));
    crc = uint16_t(crc ^ (crc << 12));
    crc = uint16_t(crc ^ ((crc & 0xFF) << 5));
  }
  return crc;
}

size_t cobs_encode(const uint8_t* in, size_t n, uint8_t* out) {
  size_t code_at = 0, o = 1;
  uint8_t code = 1;
  for (size_t i = 0; i < n; ++i) {
    if (in[i] == 0) {
      out[code_at] = code;
      code_at = o++;
      code = 1;
    } else {
      out[o++] = in[i];
      if (++code == 0xFF && i + 1 < n) {
        out[code_at] = code;
        code_at = o++;
        code = 1;
      }
    }
  }
  out[code_at] = code;
  return o;
}

int cobs_decode(const uint8_t* in, size_t n, uint8_t* out, size_t cap) {
  size_t i = 0, o = 0;
  while (i < n) {
    uint8_t code = in[i++];
    if (code == 0) return -1;
    for (uint8_t k = 1; k < code; ++k) {
      if (i >= n || in[i] == 0 || o >= cap) return -1;
      out[o++] = in[i++];
    }
    if (code != 0xFF && i < n) {
      if (o >= cap) return -1;
      out[o++] = 0;
    }
  }
  return int(o);
}

FrameError parse_decoded(const uint8_t* d, size_t n, Frame& f) {
  return n < 5 ? FrameError::TooShort : parse_decoded(d, n, f, crc16_ccitt(d, n - 2));
}

FrameError parse_decoded(const uint8_t* d, size_t n, Frame& f, uint16_t crc) {
  if (n < 5) return FrameError::TooShort;
  if (n > kMaxDecoded) return FrameError::TooLong;
  uint16_t want = uint16_t((d[n - 2] << 8) | d[n - 1]);
  if (crc != want) return FrameError::Crc;
  if (d[0] != kProtocolVersion) return FrameError::Version;
  f.version = d[0];
  f.type = d[1];
  f.seq = d[2];
  f.len = uint8_t(n - 5);
  f.payload = d + 3;
  return FrameError::None;
}

namespace {

// The frame body (version, type, seq, payload a, payload b, crc) as up to five contiguous pieces,
// read in order by a cursor; the COBS encoder looks ahead through it for the next zero.
struct Pieces {
  const uint8_t* p[4];
  size_t n[4];
  uint8_t count = 0;
  void add(const uint8_t* d, size_t len) {
    if (len == 0) return;
    p[count] = d;
    n[count++] = len;
  }
};

struct Cursor {
  const Pieces& ps;
  uint8_t piece = 0;
  size_t off = 0;
  bool done() const { return piece >= ps.count; }
  uint8_t peek() const { return ps.p[piece][off]; }
  void next() {
    if (++off == ps.n[piece]) {
      ++piece;
      off = 0;
    }
  }
};

}  // namespace

size_t write_frame(WriteFn write, void* ctx, uint8_t type, uint8_t seq, const uint8_t* a, size_t na,
                   const uint8_t* b, size_t nb) {
  if (na + nb > kMaxPayload) return 0;
  const uint8_t head[3] = {kProtocolVersion, type, seq};
  uint16_t crc = crc16_ccitt(head, 3);
  crc = crc16_ccitt(a, na, crc);
  crc = crc16_ccitt(b, nb, crc);
  const uint8_t tail[2] = {uint8_t(crc >> 8), uint8_t(crc)};
  Pieces ps;
  ps.add(head, 3);
  ps.add(a, na);
  ps.add(b, nb);
  ps.add(tail, 2);
  // COBS, as cobs_encode(): each block is a code byte (1 + the number of non-zero bytes that follow,
  // at most 254) and those bytes; a block shorter than 254 stands for a zero after it, except the last.
  size_t total = 0;
  Cursor c{ps};
  for (;;) {
    Cursor scan = c;
    uint8_t run = 0;
    while (!scan.done() && run < 254 && scan.peek() != 0) {
      scan.next();
      ++run;
    }
    const uint8_t code = uint8_t(run + 1);
    write(ctx, &code, 1);
    total += 1 + run;
    while (run > 0) {  // the block's bytes, one contiguous span per piece
      const size_t left = ps.n[c.piece] - c.off;
      const uint8_t k = left < run ? uint8_t(left) : run;
      write(ctx, ps.p[c.piece] + c.off, k);
      run = uint8_t(run - k);
      c.off += k;
      if (c.off == ps.n[c.piece]) {
        ++c.piece;
        c.off = 0;
      }
    }
    if (c.done()) break;
    if (code == 0xFF) continue;  // a full block implies no zero: the next one starts here
    c.next();                    // the zero this block stands for
    if (c.done()) {              // the body ended with a zero: an empty last block
      const uint8_t one = 1;
      write(ctx, &one, 1);
      ++total;
      break;
    }
  }
  const uint8_t delim = 0;
  write(ctx, &delim, 1);
  return total + 1;
}

namespace {
struct Buffer {
  uint8_t* out;
  size_t n;
};
void to_buffer(void* ctx, const uint8_t* d, size_t n) {
  Buffer& b = *static_cast<Buffer*>(ctx);
  std::memcpy(b.out + b.n, d, n);
  b.n += n;
}
}  // namespace

size_t encode_frame(uint8_t type, uint8_t seq, const uint8_t* payload, size_t len, uint8_t* out,
                    size_t cap) {
  if (len > kMaxPayload || cap < kMaxEncoded) return 0;
  Buffer b{out, 0};
  return write_frame(to_buffer, &b, type, seq, payload, len);
}

bool FrameReader::finish() {
  if (n_ == 0 && !overflow_) return false;  // empty block between delimiters: ignored
  if (overflow_) {
    err_ = FrameError::TooLong;
  } else {
    // COBS in place (the output never overtakes the input), the CRC over the decoded bytes but the last two.
    size_t i = 0, o = 0;
    bool cut = false;
    while (i < n_) {
      const uint8_t code = buf_[i++];
      if (size_t(code - 1) > n_ - i) {  // the block runs past the delimiter
        cut = true;
        break;
      }
      for (uint8_t k = 1; k < code; ++k) buf_[o++] = buf_[i++];
      if (code != 0xFF && i < n_) buf_[o++] = 0;
    }
    if (cut) {
      err_ = FrameError::Cobs;
    } else if (o < 5) {
      err_ = FrameError::TooShort;
    } else {
      uint16_t crc = 0xFFFF;
      const uint8_t* d = buf_;
      for (size_t k = o - 2; k; --k) {  // crc16_ccitt, inlined
        crc = uint16_t((crc >> 8) | (crc << 8));
        crc = uint16_t(crc ^ *d++);
        crc = uint16_t(crc ^ ((crc & 0xFF) >> 4));
        crc = uint16_t(crc ^ (crc << 12));
        crc = uint16_t(crc ^ ((crc & 0xFF) << 5));
      }
      err_ = parse_decoded(buf_, o, frame_, crc);
    }
  }
  n_ = 0;
  overflow_ = false;
  return true;
}

}  // namespace rig
