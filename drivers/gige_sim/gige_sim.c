/* Virtual-flume GigE Vision cameras: one Aravis ArvGvFakeCamera per serial, on loopback.
 *
 *   tankside-gige-sim --bank PATH --serial S [--serial S2 ...] [--lost-ratio R] [--fps F]
 *                     [--trigger-port P] [--address-base 127.42.0.10] [--seed N]
 *
 * Everything a host sees -- discovery, GVCP register access, GVSP streaming, lost packets -- is Aravis'
 * own fake-camera code (libaravis-0.8).  This program only supplies what a fake camera cannot know:
 *
 * - the images: a fill-pattern callback copies the virtual flume's irradiance for the frame's scene time
 *   out of a bank of pre-rendered frames (a file written by the Python side, mapped read-only: see
 *   drivers/cameras/gige_sim.py for the layout), crops the ROI, bins, and applies the sensor model of
 *   drivers/cameras/sim.py (exposure and gain scale the signal; shot and read noise; clipping);
 * - the trigger input: the simulated board's trigger line arrives as UDP datagrams (the "trigger cable",
 *   one 16-byte datagram per rising edge: "TRG1", u32 edge count, u64 board time in µs, little-endian) on
 *   127.0.0.1:P.  A camera in trigger mode that is acquiring takes each edge as one trigger: it raises the
 *   fake camera's TriggerSoftware register (Aravis' fake camera fires only on that source, so these cameras
 *   are set to TriggerSource = Software) and the frame it sends carries the trigger count since
 *   AcquisitionStart as its GVSP frame id and the edge's board time (ns) as its timestamp;
 * - an address per camera: an ArvGvFakeCamera binds GVCP to <interface address>:3956, so two of them on
 *   127.0.0.1 collide (the second answers discovery, but every command reaches the first).  Each camera
 *   gets its own address in 127.0.0.0/8 (all local on Linux, nothing to configure), announced to Aravis
 *   through getifaddrs(), which this program extends with one loopback entry per camera.
 *
 * Prints one JSON line when every camera listens: {"ready": true, "cameras": [...], "trigger_in": ...};
 * SIGUSR1 prints a statistics line; SIGTERM/SIGINT stop it (statistics printed last).
 */
#define _GNU_SOURCE
#include <arpa/inet.h>
#include <arv.h>
#include <dlfcn.h>
#include <errno.h>
#include <fcntl.h>
#include <ifaddrs.h>
#include <math.h>
#include <net/if.h>
#include <netinet/in.h>
#include <poll.h>
#include <pthread.h>
#include <signal.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#define MAX_CAMERAS 8
#define PENDING 32             /* triggers a camera queues while busy (more are missed, as on a real one) */
#define GVCP_PORT 3956
#define WAKE_PERIOD_US 2100.0  /* fake camera's poll period in trigger mode: latency of a trigger */
#define BANK_MAGIC "TSGIGE1"
#define NOISE_PAD_X 67
#define NOISE_PAD_Y 61
#define K0_E_PER_DN 39.0f      /* sensor model of drivers/cameras/sim.py */
#define READ_NOISE_DN 0.5f
#define BLACK_DN 2.0f
#define NOISE_VARIANTS 2       /* noise drawn anew for alternate wave periods (frames of one period differ) */
#define CACHE_LIMIT_BYTES (768u * 1024u * 1024u)  /* per camera: larger modes form every frame on the spot */

/* What the sensor is set to: a frame formed for one mode is valid for that mode only. */
typedef struct {
  uint32_t exposure_us, gain, bx, by, x0, y0, w, h, pf;
} Mode;

/* GigE Vision bootstrap registers (GigE Vision 2.0, table 28-1) */
#define GVBS_MANUFACTURER_NAME 0x0048
#define GVBS_MODEL_NAME 0x0068
#define GVBS_MANUFACTURER_INFO 0x00a8

typedef struct {
  char magic[8];
  uint32_t header_bytes, n_views, width, height, n_still, n_phase;
  double freq_hz, wave_start_s, ref_exposure_us, ref_gain_db;
} BankHeader;

typedef struct {
  uint32_t count;
  uint64_t board_us;
} Pulse;

typedef struct {
  int index, view;
  char serial[16], address[32];
  ArvGvFakeCamera *gv;
  ArvFakeCamera *fake;
  pthread_mutex_t lock;
  int acquiring;               /* acquisition seen running (reset of the counters on each start) */
  uint32_t pulses;             /* trigger edges taken since AcquisitionStart */
  Pulse pending[PENDING];
  int n_pending;
  int have_t0;
  uint64_t t0_board_us;        /* board time of trigger 1 (scene time 0) */
  int64_t acq_start_us;        /* monotonic µs of AcquisitionStart (free run scene time) */
  uint32_t free_frames;        /* frames since AcquisitionStart without a pulse */
  uint64_t sent, missed, stray, total_pulses;
  uint64_t fill_us;            /* time spent in the fill callback, µs */
  uint64_t cache_hits;         /* frames copied from the frame cache */
  pthread_mutex_t cache_lock;
  Mode cache_mode;
  uint8_t *cache, *cache_valid;
  pthread_t warm;
  int warned_source;
  float *noise;                /* (H + pad) x (W + pad) standard normals */
  uint64_t rng;
} Cam;

static Cam cams[MAX_CAMERAS];
static int n_cams = 0;
static const BankHeader *bank = NULL;
static const uint16_t *bank_px = NULL;
static volatile sig_atomic_t g_quit = 0, g_stats = 0;

/* ---- getifaddrs(): the real list plus one loopback entry per camera address ------------------------- */
typedef struct {
  struct ifaddrs ifa;
  struct sockaddr_in addr, mask, broad;
  char name[IFNAMSIZ];
} FakeIf;
static FakeIf fake_ifs[MAX_CAMERAS];
static int n_fake_ifs = 0;

int getifaddrs(struct ifaddrs **ifap) {
  static int (*real)(struct ifaddrs **) = NULL;
  if (real == NULL) real = (int (*)(struct ifaddrs **))dlsym(RTLD_NEXT, "getifaddrs");
  if (real == NULL) return -1;
  int r = real(ifap);
  if (r != 0 || n_fake_ifs == 0) return r;
  struct ifaddrs **tail = ifap;
  while (*tail != NULL) tail = &(*tail)->ifa_next;
  *tail = &fake_ifs[0].ifa;
  return 0;
}

void freeifaddrs(struct ifaddrs *ifa) {
  static void (*real)(struct ifaddrs *) = NULL;
  if (real == NULL) real = (void (*)(struct ifaddrs *))dlsym(RTLD_NEXT, "freeifaddrs");
  if (ifa == NULL || n_fake_ifs == 0) {
    if (real) real(ifa);
    return;
  }
  if (ifa == &fake_ifs[0].ifa) return;  /* a list of ours only: nothing was allocated */
  for (struct ifaddrs *p = ifa; p != NULL; p = p->ifa_next)
    if (p->ifa_next == &fake_ifs[0].ifa) {
      p->ifa_next = NULL;
      break;
    }
  if (real) real(ifa);
}

static void add_fake_if(const char *address, int i) {
  FakeIf *f = &fake_ifs[n_fake_ifs];
  memset(f, 0, sizeof(*f));
  snprintf(f->name, sizeof(f->name), "tsgige%d", i);
  f->addr.sin_family = f->mask.sin_family = f->broad.sin_family = AF_INET;
  inet_pton(AF_INET, address, &f->addr.sin_addr);
  f->broad.sin_addr = f->addr.sin_addr;  /* no subnet broadcast: discovery comes on 255.255.255.255 */
  f->mask.sin_addr.s_addr = htonl(0xff000000u);
  f->ifa.ifa_name = f->name;
  f->ifa.ifa_flags = IFF_UP | IFF_LOOPBACK | IFF_RUNNING;
  f->ifa.ifa_addr = (struct sockaddr *)&f->addr;
  f->ifa.ifa_netmask = (struct sockaddr *)&f->mask;
  f->ifa.ifa_ifu.ifu_broadaddr = (struct sockaddr *)&f->broad;
  if (n_fake_ifs > 0) fake_ifs[n_fake_ifs - 1].ifa.ifa_next = &f->ifa;
  n_fake_ifs++;
}

/* ---- helpers ------------------------------------------------------------------------------------------ */
static int usage(const char *why) {
  fprintf(stderr, "tankside-gige-sim: %s\n", why);
  return 2;
}

static int64_t mono_us(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (int64_t)ts.tv_sec * 1000000 + ts.tv_nsec / 1000;
}

static uint64_t splitmix(uint64_t *s) {
  uint64_t z = (*s += 0x9E3779B97F4A7C15ull);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

static double uniform01(uint64_t *s) { return ((double)(splitmix(s) >> 11) + 0.5) / 9007199254740992.0; }

static uint32_t reg(ArvFakeCamera *f, guint32 address) {
  guint32 v = 0;
  arv_fake_camera_read_register(f, address, &v);
  return v;
}

/* An address in 127.0.0.0/8 whose GVCP port nobody holds, from `base` on. */
static int free_address(uint32_t *next_host, char *out, size_t n) {
  for (int tries = 0; tries < 4096; tries++) {
    uint32_t host = (*next_host)++;
    if ((host >> 24) != 127u || (host & 0xffu) == 0 || (host & 0xffu) == 255) continue;
    int s = socket(AF_INET, SOCK_DGRAM, 0);
    if (s < 0) return -1;
    struct sockaddr_in a = {0};
    a.sin_family = AF_INET;
    a.sin_port = htons(GVCP_PORT);
    a.sin_addr.s_addr = htonl(host);
    int ok = bind(s, (struct sockaddr *)&a, sizeof(a)) == 0;
    close(s);
    if (ok) {
      inet_ntop(AF_INET, &a.sin_addr, out, (socklen_t)n);
      return 0;
    }
  }
  return -1;
}

/* ---- acquisition state --------------------------------------------------------------------------------- */
/* Called with c->lock held: notices AcquisitionStart / AcquisitionStop and resets the counters. */
static void track_acquisition(Cam *c) {
  int on = arv_fake_camera_get_acquisition_status(c->fake) != 0 &&
           arv_fake_camera_get_control_channel_privilege(c->fake) != 0;
  if (on && !c->acquiring) {
    c->pulses = 0;
    c->n_pending = 0;
    c->have_t0 = 0;
    c->free_frames = 0;
    c->acq_start_us = mono_us();
  }
  c->acquiring = on;
}

static void on_pulse(Cam *c, const Pulse *edge) {
  pthread_mutex_lock(&c->lock);
  track_acquisition(c);
  c->total_pulses++;
  if (c->acquiring && reg(c->fake, ARV_FAKE_CAMERA_REGISTER_TRIGGER_MODE) == 1) {
    if (reg(c->fake, ARV_FAKE_CAMERA_REGISTER_TRIGGER_SOURCE) != 1 && !c->warned_source) {
      fprintf(stderr, "tankside-gige-sim: camera %s: trigger pulses arrive on the cable but TriggerSource is not "
              "Software (Aravis' fake camera fires only on Software): no frames\n", c->serial);
      c->warned_source = 1;
    }
    c->pulses++;
    if (!c->have_t0) {
      c->have_t0 = 1;
      c->t0_board_us = edge->board_us;
    }
    if (c->n_pending < PENDING) {
      c->pending[c->n_pending].count = c->pulses;
      c->pending[c->n_pending].board_us = edge->board_us;
      c->n_pending++;
      arv_fake_camera_write_register(c->fake, ARV_FAKE_CAMERA_REGISTER_TRIGGER_SOFTWARE, 1);
    } else {
      c->missed++;  /* the camera is still busy with earlier triggers: this one is lost (a frame id gap) */
    }
  }
  pthread_mutex_unlock(&c->lock);
}

/* ---- images -------------------------------------------------------------------------------------------- */

static Mode current_mode(ArvFakeCamera *f) {
  Mode m;
  m.exposure_us = reg(f, ARV_FAKE_CAMERA_REGISTER_EXPOSURE_TIME_US);
  m.gain = reg(f, ARV_FAKE_CAMERA_REGISTER_GAIN_RAW);
  m.bx = reg(f, ARV_FAKE_CAMERA_REGISTER_BINNING_HORIZONTAL);
  m.by = reg(f, ARV_FAKE_CAMERA_REGISTER_BINNING_VERTICAL);
  m.x0 = reg(f, ARV_FAKE_CAMERA_REGISTER_X_OFFSET);
  m.y0 = reg(f, ARV_FAKE_CAMERA_REGISTER_Y_OFFSET);
  m.w = reg(f, ARV_FAKE_CAMERA_REGISTER_WIDTH);
  m.h = reg(f, ARV_FAKE_CAMERA_REGISTER_HEIGHT);
  m.pf = reg(f, ARV_FAKE_CAMERA_REGISTER_PIXEL_FORMAT);
  if (m.bx < 1) m.bx = 1;
  if (m.by < 1) m.by = 1;
  return m;
}

static int same_mode(const Mode *a, const Mode *b) { return memcmp(a, b, sizeof(Mode)) == 0; }
static int mode_bpp(const Mode *m) { return m->pf == ARV_PIXEL_FORMAT_MONO_16 ? 2 : 1; }
static size_t mode_bytes(const Mode *m) { return (size_t)m->w * m->h * mode_bpp(m); }

static uint32_t n_bank_frames(void) { return bank->n_still + bank->n_phase; }

/* Bank frame (0..still+phases-1) of scene time t_s, and the noise variant: alternating wave periods (still
 * frames: alternating frames) draw different noise. */
static uint32_t bank_index(double t_s, uint64_t frame_no, uint32_t *variant) {
  const BankHeader *h = bank;
  if (t_s < h->wave_start_s || h->n_phase == 0) {
    uint64_t k = h->n_still ? frame_no % h->n_still : 0;
    *variant = (uint32_t)((frame_no / (h->n_still ? h->n_still : 1)) % NOISE_VARIANTS);
    return (uint32_t)k;
  }
  double x = (t_s - h->wave_start_s) * h->freq_hz * h->n_phase;
  uint64_t j = (uint64_t)floor(x + 0.5);
  *variant = (uint32_t)((j / h->n_phase) % NOISE_VARIANTS);
  return h->n_still + (uint32_t)(j % h->n_phase);
}

static const uint16_t *bank_view(int view, uint32_t f) {
  size_t per = (size_t)bank->width * bank->height;
  return bank_px + ((size_t)view * n_bank_frames() + f) * per;
}

/* The sensor model of drivers/cameras/sim.py on bank frame `src`: ROI, binning, exposure and gain, shot and
 * read noise (the camera's noise bank from offset dy, dx), clipping; Mono8 or Mono16 into `out`. */
static void form(const Cam *c, const Mode *m, const uint16_t *src, uint8_t *out, int dy, int dx) {
  const BankHeader *bh = bank;
  const int bpp = mode_bpp(m), bx = (int)m->bx, by = (int)m->by, x0 = (int)m->x0, y0 = (int)m->y0;
  const int w = (int)m->w, h = (int)m->h;
  if (m->pf != ARV_PIXEL_FORMAT_MONO_8 && m->pf != ARV_PIXEL_FORMAT_MONO_16) {
    memset(out, 0, mode_bytes(m));  /* colour formats: not a monochrome flume camera */
    return;
  }
  const int W = (int)bh->width, H = (int)bh->height, NW = W + NOISE_PAD_X;
  const float gain_db = (float)m->gain;
  const float g = powf(10.0f, gain_db / 20.0f);
  const float k = (float)(m->exposure_us / bh->ref_exposure_us) *
                  powf(10.0f, (gain_db - (float)bh->ref_gain_db) / 20.0f);
  const float a = k * (255.0f / 65535.0f) / (float)(bx * by);
  const float gk = g / K0_E_PER_DN, r2 = (READ_NOISE_DN * g) * (READ_NOISE_DN * g);
  const float full = bpp == 2 ? 65535.0f : 255.0f, scale = bpp == 2 ? 257.0f : 1.0f;
  float *row = (float *)malloc(sizeof(float) * (size_t)w);
  if (row == NULL) return;
  for (int y = 0; y < h; y++) {
    const int sy = (y0 + y) * by;
    const float *nz = c->noise + (size_t)((y + dy) % (H + NOISE_PAD_Y)) * NW + dx;
    if (bx == 1 && by == 1 && sy < H && x0 + w <= W) {
      const uint16_t *s = src + (size_t)sy * W + x0;
      for (int x = 0; x < w; x++) row[x] = (float)s[x];
    } else {
      for (int x = 0; x < w; x++) {
        float acc = 0.0f;
        const int sx = (x0 + x) * bx;
        for (int j = 0; j < by; j++)
          for (int i = 0; i < bx; i++)
            if (sy + j < H && sx + i < W) acc += (float)src[(size_t)(sy + j) * W + sx + i];
        row[x] = acc;
      }
    }
    if (bpp == 1) {
      uint8_t *d = out + (size_t)y * w;
      for (int x = 0; x < w; x++) {
        float s = row[x] * a + BLACK_DN;
        float o = s + sqrtf(s * gk + r2) * nz[x];
        o = o < 0.0f ? 0.0f : (o > full ? full : o);
        d[x] = (uint8_t)(o + 0.5f);
      }
    } else {
      uint16_t *d = (uint16_t *)(void *)out + (size_t)y * w;
      for (int x = 0; x < w; x++) {
        float s = row[x] * a + BLACK_DN;
        float o = (s + sqrtf(s * gk + r2) * nz[x]) * scale;
        o = o < 0.0f ? 0.0f : (o > full ? full : o);
        d[x] = (uint16_t)(o + 0.5f);
      }
    }
  }
  free(row);
}

/* Noise offsets of (variant, frame): fixed, so a cached frame is the frame formed on the spot. */
static void noise_offsets(uint32_t variant, uint32_t f, int *dy, int *dx) {
  uint64_t s = ((uint64_t)variant << 32) ^ (f * 0x9E3779B97F4A7C15ull) ^ 0x5DEECE66Dull;
  *dy = (int)(splitmix(&s) % NOISE_PAD_Y);
  *dx = (int)(splitmix(&s) % NOISE_PAD_X);
}

/* The frame cache: every (variant, bank frame) formed once for the camera's current mode by a worker thread
 * once the settings have not changed for 50 ms, so the fill callback only copies (forming a 2048x1536 frame
 * costs ~10 ms; a frame not yet cached is formed on the spot). */
static void *warm_thread(void *arg) {
  Cam *c = (Cam *)arg;
  const uint32_t nf = n_bank_frames();
  uint8_t *tmp = NULL;
  size_t tmp_bytes = 0;
  Mode last = current_mode(c->fake);
  while (!g_quit) {
    usleep(50000);
    Mode m = current_mode(c->fake);
    if (!same_mode(&m, &last)) {  /* settings still changing (a host configuring): wait until they settle */
      last = m;
      continue;
    }
    size_t fb = mode_bytes(&m);
    size_t need = fb * nf * NOISE_VARIANTS;
    pthread_mutex_lock(&c->cache_lock);
    int fresh = !(c->cache != NULL && same_mode(&m, &c->cache_mode));
    if (fresh) {
      free(c->cache);
      free(c->cache_valid);
      c->cache = NULL;
      c->cache_valid = NULL;
      c->cache_mode = m;
      if (need <= CACHE_LIMIT_BYTES) {
        c->cache = (uint8_t *)malloc(need);
        c->cache_valid = (uint8_t *)calloc((size_t)nf * NOISE_VARIANTS, 1);
        if (c->cache_valid == NULL) {
          free(c->cache);
          c->cache = NULL;
        }
      }
    }
    int have = c->cache != NULL;
    pthread_mutex_unlock(&c->cache_lock);
    if (!have) continue;
    if (tmp_bytes < fb) {
      free(tmp);
      tmp = (uint8_t *)malloc(fb);
      tmp_bytes = tmp ? fb : 0;
      if (tmp == NULL) continue;
    }
    for (uint32_t v = 0; v < NOISE_VARIANTS && !g_quit; v++)
      for (uint32_t f = 0; f < nf && !g_quit; f++) {
        size_t slot = (size_t)v * nf + f;
        pthread_mutex_lock(&c->cache_lock);
        int done = c->cache == NULL || !same_mode(&m, &c->cache_mode) || c->cache_valid[slot];
        pthread_mutex_unlock(&c->cache_lock);
        if (done) continue;
        int dy, dx;
        noise_offsets(v, f, &dy, &dx);
        form(c, &m, bank_view(c->view, f), tmp, dy, dx);
        pthread_mutex_lock(&c->cache_lock);
        if (c->cache != NULL && same_mode(&m, &c->cache_mode)) {
          memcpy(c->cache + slot * fb, tmp, fb);
          c->cache_valid[slot] = 1;
        }
        pthread_mutex_unlock(&c->cache_lock);
      }
  }
  free(tmp);
  return NULL;
}

static void fill(ArvBuffer *buffer, void *data, guint32 exposure_us, guint32 gain_raw, ArvPixelFormat pf) {
  Cam *c = (Cam *)data;
  int64_t now = mono_us();
  Pulse p = {0, 0};
  int have_pulse = 0;
  uint32_t free_no = 0;
  int64_t acq0 = now;
  uint64_t t0 = 0;
  pthread_mutex_lock(&c->lock);
  track_acquisition(c);
  if (c->n_pending > 0) {
    p = c->pending[0];
    have_pulse = 1;
    memmove(c->pending, c->pending + 1, (size_t)(c->n_pending - 1) * sizeof(Pulse));
    c->n_pending--;
    if (c->n_pending > 0)  /* more triggers queued: fire again on the next wake-up */
      arv_fake_camera_write_register(c->fake, ARV_FAKE_CAMERA_REGISTER_TRIGGER_SOFTWARE, 1);
  } else {
    free_no = ++c->free_frames;
    if (reg(c->fake, ARV_FAKE_CAMERA_REGISTER_TRIGGER_MODE) == 1) c->stray++;  /* host's own TriggerSoftware */
  }
  acq0 = c->acq_start_us;
  t0 = c->t0_board_us;
  c->sent++;
  pthread_mutex_unlock(&c->lock);

  double t_s;
  uint64_t id;
  if (have_pulse) {
    t_s = (double)(p.board_us - t0) / 1e6;
    id = p.count;
    arv_buffer_set_timestamp(buffer, p.board_us * 1000ull);
  } else {
    t_s = (double)(now - acq0) / 1e6;
    id = free_no;
    arv_buffer_set_timestamp(buffer, (uint64_t)now * 1000ull);
  }
  arv_buffer_set_frame_id(buffer, ((id - 1) % 65535u) + 1u);  /* GVSP block id: 16 bits, 0 is invalid */

  Mode m = current_mode(c->fake);
  m.exposure_us = exposure_us;
  m.gain = gain_raw;
  m.pf = (uint32_t)pf;
  gint bx0, by0, bw, bh;
  arv_buffer_get_image_region(buffer, &bx0, &by0, &bw, &bh);
  m.x0 = (uint32_t)bx0;
  m.y0 = (uint32_t)by0;
  m.w = (uint32_t)bw;
  m.h = (uint32_t)bh;
  uint8_t *out = (uint8_t *)(uintptr_t)arv_buffer_get_data(buffer, NULL);
  size_t fb = mode_bytes(&m);
  if (out != NULL && m.w > 0 && m.h > 0 && fb <= arv_fake_camera_get_payload(c->fake)) {
    uint32_t variant;
    uint32_t f = bank_index(t_s, id, &variant);
    int hit = 0;
    pthread_mutex_lock(&c->cache_lock);
    size_t slot = (size_t)variant * n_bank_frames() + f;
    if (c->cache != NULL && same_mode(&m, &c->cache_mode) && c->cache_valid[slot]) {
      memcpy(out, c->cache + slot * fb, fb);
      hit = 1;
    }
    pthread_mutex_unlock(&c->cache_lock);
    if (!hit) {
      int dy, dx;
      noise_offsets(variant, f, &dy, &dx);
      form(c, &m, bank_view(c->view, f), out, dy, dx);
    }
    pthread_mutex_lock(&c->lock);
    c->cache_hits += (uint64_t)hit;
    pthread_mutex_unlock(&c->lock);
  }
  int64_t took = mono_us() - now;
  pthread_mutex_lock(&c->lock);
  c->fill_us += (uint64_t)took;
  pthread_mutex_unlock(&c->lock);
}

/* ---- the trigger cable --------------------------------------------------------------------------------- */
static int cable_fd = -1;

static void *cable_thread(void *unused) {
  (void)unused;
  uint8_t msg[64];
  while (!g_quit) {
    struct pollfd p = {cable_fd, POLLIN, 0};
    int n = poll(&p, 1, 5);
    for (int i = 0; i < n_cams; i++) {  /* AcquisitionStart between pulses restarts the count */
      pthread_mutex_lock(&cams[i].lock);
      track_acquisition(&cams[i]);
      pthread_mutex_unlock(&cams[i].lock);
    }
    if (n <= 0) continue;
    ssize_t r;
    while ((r = recv(cable_fd, msg, sizeof(msg), MSG_DONTWAIT)) > 0) {
      if (r < 16 || memcmp(msg, "TRG1", 4) != 0) continue;
      Pulse edge;
      memcpy(&edge.count, msg + 4, 4);
      memcpy(&edge.board_us, msg + 8, 8);
      for (int i = 0; i < n_cams; i++) on_pulse(&cams[i], &edge);
    }
  }
  return NULL;
}

static void print_stats(const char *key) {
  printf("{\"%s\": [", key);
  for (int i = 0; i < n_cams; i++) {
    Cam *c = &cams[i];
    unsigned ready = 0;
    pthread_mutex_lock(&c->cache_lock);
    for (size_t j = 0; c->cache_valid != NULL && j < (size_t)n_bank_frames() * NOISE_VARIANTS; j++) ready += c->cache_valid[j];
    pthread_mutex_unlock(&c->cache_lock);
    pthread_mutex_lock(&c->lock);
    printf("%s{\"serial\": \"%s\", \"frames_sent\": %llu, \"pulses\": %llu, \"triggers_missed\": %llu, "
           "\"frames_without_pulse\": %llu, \"fill_ms_mean\": %.3f, \"cache_hits\": %llu, \"cache_ready\": %u, \"cache_size\": %u, \"acquiring\": %s}",
           i ? ", " : "", c->serial, (unsigned long long)c->sent, (unsigned long long)c->total_pulses, (unsigned long long)c->missed,
           (unsigned long long)c->stray, c->sent ? (double)c->fill_us / 1000.0 / (double)c->sent : 0.0,
           (unsigned long long)c->cache_hits, ready, n_bank_frames() * NOISE_VARIANTS, c->acquiring ? "true" : "false");
    pthread_mutex_unlock(&c->lock);
  }
  printf("]}\n");
  fflush(stdout);
}

static void on_signal(int s) {
  if (s == SIGUSR1)
    g_stats = 1;
  else
    g_quit = 1;
}

int main(int argc, char **argv) {
  const char *bank_path = NULL, *serials[MAX_CAMERAS];
  int n_serials = 0, trigger_port = 0;
  double lost = 0.0, fps = 25.0;
  uint64_t seed = 1;
  struct in_addr base;
  inet_pton(AF_INET, "127.42.0.10", &base);
  for (int i = 1; i < argc; i++) {
    const char *a = argv[i];
    if (i + 1 >= argc) return usage("every option takes a value");
    const char *v = argv[++i];
    if (strcmp(a, "--bank") == 0) bank_path = v;
    else if (strcmp(a, "--serial") == 0) {
      if (n_serials >= MAX_CAMERAS) return usage("at most 8 cameras");
      if (strlen(v) == 0 || strlen(v) >= 16) return usage("--serial must have 1 to 15 characters");
      serials[n_serials++] = v;
    } else if (strcmp(a, "--lost-ratio") == 0) lost = atof(v);
    else if (strcmp(a, "--fps") == 0) fps = atof(v);
    else if (strcmp(a, "--trigger-port") == 0) trigger_port = atoi(v);
    else if (strcmp(a, "--seed") == 0) seed = strtoull(v, NULL, 10);
    else if (strcmp(a, "--address-base") == 0) {
      if (inet_pton(AF_INET, v, &base) != 1 || (ntohl(base.s_addr) >> 24) != 127u)
        return usage("--address-base must be an address in 127.0.0.0/8");
    } else return usage("unknown option (see the header of drivers/gige_sim/gige_sim.c)");
  }
  if (bank_path == NULL || n_serials == 0) return usage("need --bank PATH and at least one --serial");
  if (!(lost >= 0.0 && lost <= 1.0)) return usage("--lost-ratio must be in [0, 1]");
  if (!(fps > 0.0 && fps <= 1000.0)) return usage("--fps must be in (0, 1000] Hz");
  if (trigger_port < 0 || trigger_port > 65535) return usage("--trigger-port must be 0..65535");

  int fd = open(bank_path, O_RDONLY);
  struct stat st;
  if (fd < 0 || fstat(fd, &st) != 0) return usage("cannot open --bank");
  void *map = mmap(NULL, (size_t)st.st_size, PROT_READ, MAP_SHARED, fd, 0);
  close(fd);
  if (map == MAP_FAILED) return usage("cannot map --bank");
  bank = (const BankHeader *)map;
  if ((size_t)st.st_size < sizeof(BankHeader) || memcmp(bank->magic, BANK_MAGIC, 8) != 0)
    return usage("--bank is not a Tankside frame bank");
  size_t need = bank->header_bytes + (size_t)bank->n_views * (bank->n_still + bank->n_phase) *
                bank->width * bank->height * sizeof(uint16_t);
  if (bank->n_views == 0 || bank->width < 16 || bank->height < 16 || bank->n_still + bank->n_phase == 0 ||
      (size_t)st.st_size < need)
    return usage("--bank is truncated or empty");
  bank_px = (const uint16_t *)(const void *)((const char *)map + bank->header_bytes);

  cable_fd = socket(AF_INET, SOCK_DGRAM, 0);
  struct sockaddr_in ca = {0};
  ca.sin_family = AF_INET;
  ca.sin_port = htons((uint16_t)trigger_port);
  ca.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  socklen_t cl = sizeof(ca);
  if (cable_fd < 0 || bind(cable_fd, (struct sockaddr *)&ca, sizeof(ca)) != 0 ||
      getsockname(cable_fd, (struct sockaddr *)&ca, &cl) != 0)
    return usage("cannot bind the trigger input on 127.0.0.1");

  g_random_set_seed((guint32)seed);  /* the fake cameras' lost packets are drawn from GLib's generator */
  uint32_t next_host = ntohl(base.s_addr);
  for (int i = 0; i < n_serials; i++) {
    Cam *c = &cams[i];
    memset(c, 0, sizeof(*c));
    c->index = i;
    c->view = i % (int)bank->n_views;
    snprintf(c->serial, sizeof(c->serial), "%s", serials[i]);
    pthread_mutex_init(&c->lock, NULL);
    pthread_mutex_init(&c->cache_lock, NULL);
    if (free_address(&next_host, c->address, sizeof(c->address)) != 0)
      return usage("no free loopback address for a camera (GVCP port 3956 taken everywhere)");
    add_fake_if(c->address, i);
    c->rng = seed * 0x9E3779B97F4A7C15ull + (uint64_t)i + 1;
    size_t nn = (size_t)(bank->width + NOISE_PAD_X) * (bank->height + NOISE_PAD_Y);
    c->noise = (float *)malloc(nn * sizeof(float));
    if (c->noise == NULL) return usage("out of memory for the noise bank");
    for (size_t j = 0; j + 1 < nn; j += 2) {  /* Box-Muller pairs */
      double u1 = uniform01(&c->rng), u2 = uniform01(&c->rng), r = sqrt(-2.0 * log(u1));
      c->noise[j] = (float)(r * cos(6.283185307179586 * u2));
      c->noise[j + 1] = (float)(r * sin(6.283185307179586 * u2));
    }
    c->noise[nn - 1] = 0.0f;
    n_cams++;
  }
  for (int i = 0; i < n_cams; i++) {
    Cam *c = &cams[i];
    c->gv = (ArvGvFakeCamera *)g_object_new(ARV_TYPE_GV_FAKE_CAMERA, "interface-name", c->address, "serial-number",
                                           c->serial, "gvsp-lost-ratio", lost, NULL);
    if (c->gv == NULL || !arv_gv_fake_camera_is_running(c->gv)) {
      fprintf(stderr, "tankside-gige-sim: camera %s could not listen on %s:%d\n", c->serial, c->address, GVCP_PORT);
      return 1;
    }
    ArvFakeCamera *f = arv_gv_fake_camera_get_fake_camera(c->gv);
    c->fake = f;
    char vendor[32] = "Tankside", model[32] = "VirtualFlume-GV", info[48];
    snprintf(info, sizeof(info), "virtual flume, view %d", c->view);
    arv_fake_camera_write_memory(f, GVBS_MANUFACTURER_NAME, sizeof(vendor), vendor);
    arv_fake_camera_write_memory(f, GVBS_MODEL_NAME, sizeof(model), model);
    arv_fake_camera_write_memory(f, GVBS_MANUFACTURER_INFO, sizeof(info), info);
    arv_fake_camera_write_register(f, ARV_FAKE_CAMERA_REGISTER_SENSOR_WIDTH, bank->width);
    arv_fake_camera_write_register(f, ARV_FAKE_CAMERA_REGISTER_SENSOR_HEIGHT, bank->height);
    arv_fake_camera_write_register(f, ARV_FAKE_CAMERA_REGISTER_WIDTH, bank->width);
    arv_fake_camera_write_register(f, ARV_FAKE_CAMERA_REGISTER_HEIGHT, bank->height);
    arv_fake_camera_write_register(f, ARV_FAKE_CAMERA_REGISTER_EXPOSURE_TIME_US, (guint32)bank->ref_exposure_us);
    arv_fake_camera_write_register(f, ARV_FAKE_CAMERA_REGISTER_GAIN_RAW, (guint32)bank->ref_gain_db);
    arv_fake_camera_write_register(f, ARV_FAKE_CAMERA_REGISTER_ACQUISITION_FRAME_PERIOD_US, (guint32)(1e6 / fps));
    arv_fake_camera_set_trigger_frequency(f, 1e6 / WAKE_PERIOD_US);
    arv_fake_camera_set_fill_pattern(f, fill, c);
  }

  pthread_t cable;
  if (pthread_create(&cable, NULL, cable_thread, NULL) != 0) return usage("cannot start the trigger input thread");
  for (int i = 0; i < n_cams; i++)
    if (pthread_create(&cams[i].warm, NULL, warm_thread, &cams[i]) != 0) return usage("cannot start a cache thread");
  struct sigaction sa;
  memset(&sa, 0, sizeof(sa));
  sa.sa_handler = on_signal;
  sigaction(SIGTERM, &sa, NULL);
  sigaction(SIGINT, &sa, NULL);
  sigaction(SIGUSR1, &sa, NULL);
  signal(SIGPIPE, SIG_IGN);

  char port[16];
  snprintf(port, sizeof(port), "%d", ntohs(ca.sin_port));
  printf("{\"ready\": true, \"pid\": %d, \"trigger_in\": \"127.0.0.1:%s\", \"lost_ratio\": %g, \"cameras\": [",
         (int)getpid(), port, lost);
  for (int i = 0; i < n_cams; i++)
    printf("%s{\"serial\": \"%s\", \"address\": \"%s\", \"view\": %d, \"sensor\": [%u, %u]}", i ? ", " : "",
           cams[i].serial, cams[i].address, cams[i].view, bank->width, bank->height);
  printf("]}\n");
  fflush(stdout);
  const pid_t parent = getppid();
  while (!g_quit) {
    usleep(50000);
    if (g_stats) {
      g_stats = 0;
      print_stats("stats");
    }
    if (getppid() != parent) g_quit = 1;  /* the launcher is gone */
  }
  g_quit = 1;
  pthread_join(cable, NULL);
  for (int i = 0; i < n_cams; i++) pthread_join(cams[i].warm, NULL);
  print_stats("final");
  for (int i = 0; i < n_cams; i++) g_object_unref(cams[i].gv);
  return 0;
}
