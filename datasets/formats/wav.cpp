#include "datasets/formats/wav.h"

#include <samplerate.h>
#include <sndfile.h>

#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <functional>
#include <limits>
#include <memory>
#include <string>

#include "core/atomic_file.h"
#include "core/error.h"
#include "core/input_file.h"
#include "datasets/formats/inspect.h"

namespace tb {

namespace {

// libsndfile virtual I/O over bytes in memory (reading) or a growing string (writing).
struct MemoryFile {
  std::string_view in;
  std::string out;
  bool writing = false;
  sf_count_t pos = 0;
  sf_count_t size() const { return writing ? static_cast<sf_count_t>(out.size()) : static_cast<sf_count_t>(in.size()); }
};

sf_count_t vio_length(void* user) { return static_cast<MemoryFile*>(user)->size(); }

sf_count_t vio_seek(sf_count_t offset, int whence, void* user) {
  auto* f = static_cast<MemoryFile*>(user);
  sf_count_t base = 0;
  if (whence == SEEK_CUR) base = f->pos;
  else if (whence == SEEK_END) base = f->size();
  const sf_count_t target = base + offset;
  if (target < 0) return -1;
  // Reading never seeks past the end; writing may (the gap reads as zeros).
  f->pos = f->writing ? target : std::min(target, f->size());
  return f->pos;
}

sf_count_t vio_read(void* ptr, sf_count_t count, void* user) {
  auto* f = static_cast<MemoryFile*>(user);
  if (count <= 0 || f->pos >= f->size()) return 0;
  const sf_count_t n = std::min(count, f->size() - f->pos);
  std::memcpy(ptr, (f->writing ? f->out.data() : f->in.data()) + f->pos, static_cast<std::size_t>(n));
  f->pos += n;
  return n;
}

sf_count_t vio_write(const void* ptr, sf_count_t count, void* user) {
  auto* f = static_cast<MemoryFile*>(user);
  if (!f->writing || count <= 0) return 0;
  const auto end = static_cast<std::size_t>(f->pos + count);
  if (f->out.size() < end) f->out.resize(end, '\0');
  std::memcpy(f->out.data() + f->pos, ptr, static_cast<std::size_t>(count));
  f->pos += count;
  return count;
}

sf_count_t vio_tell(void* user) { return static_cast<MemoryFile*>(user)->pos; }

SF_VIRTUAL_IO memory_io() { return SF_VIRTUAL_IO{vio_length, vio_seek, vio_read, vio_write, vio_tell}; }

// libsndfile virtual I/O over an open regular file, read with pread: the
// descriptor stays ours (sf_open_fd closes it when it refuses a file, even
// when told not to).
struct DescriptorFile {
  int fd = -1;
  sf_count_t size = 0;
  sf_count_t pos = 0;
  int read_errno = 0;  // the first read error, reported after libsndfile gives up
};

sf_count_t fdio_length(void* user) { return static_cast<DescriptorFile*>(user)->size; }

sf_count_t fdio_seek(sf_count_t offset, int whence, void* user) {
  auto* f = static_cast<DescriptorFile*>(user);
  const sf_count_t base = whence == SEEK_CUR ? f->pos : whence == SEEK_END ? f->size : 0;
  if (base + offset < 0) return -1;
  f->pos = std::min(base + offset, f->size);
  return f->pos;
}

sf_count_t fdio_read(void* ptr, sf_count_t count, void* user) {
  auto* f = static_cast<DescriptorFile*>(user);
  sf_count_t done = 0;
  while (done < count) {
    const long r = pread_retrying(f->fd, static_cast<char*>(ptr) + done, static_cast<std::size_t>(count - done),
                                  static_cast<std::uint64_t>(f->pos + done));
    if (r < 0 && f->read_errno == 0) f->read_errno = errno;
    if (r <= 0) break;
    done += r;
  }
  f->pos += done;
  return done;
}

sf_count_t fdio_write(const void*, sf_count_t, void*) { return 0; }

sf_count_t fdio_tell(void* user) { return static_cast<DescriptorFile*>(user)->pos; }

SF_VIRTUAL_IO descriptor_io() { return SF_VIRTUAL_IO{fdio_length, fdio_seek, fdio_read, fdio_write, fdio_tell}; }

struct SndfileCloser {
  void operator()(SNDFILE* f) const { sf_close(f); }
};
using SndfilePtr = std::unique_ptr<SNDFILE, SndfileCloser>;

std::uint32_t get_u32(const unsigned char* p, bool big) {
  return big ? (std::uint32_t(p[0]) << 24) | (std::uint32_t(p[1]) << 16) | (std::uint32_t(p[2]) << 8) | p[3]
             : (std::uint32_t(p[3]) << 24) | (std::uint32_t(p[2]) << 16) | (std::uint32_t(p[1]) << 8) | p[0];
}
std::uint16_t get_u16(const unsigned char* p, bool big) {
  return big ? static_cast<std::uint16_t>((p[0] << 8) | p[1]) : static_cast<std::uint16_t>((p[1] << 8) | p[0]);
}

// Reads up to n bytes at an offset; returns how many were read.
using ReadAt = std::function<std::size_t(std::int64_t offset, unsigned char* out, std::size_t n)>;

WavInfo walk_wav_header(const ReadAt& read, std::int64_t file_size, const std::string& file) {
  unsigned char head[12];
  if (read(0, head, 12) != 12) throw format_error(file, "byte 0", "expected a 12-byte RIFF header, the file is shorter");
  bool big = false;
  if (std::memcmp(head, "RIFX", 4) == 0) big = true;
  else if (std::memcmp(head, "RIFF", 4) != 0)
    throw format_error(file, "byte 0", "expected 'RIFF' or 'RIFX'");
  if (std::memcmp(head + 8, "WAVE", 4) != 0) throw format_error(file, "byte 8", "expected 'WAVE'");
  WavInfo info;
  bool have_fmt = false;
  std::int64_t offset = 12;
  int block_align = 0;
  for (int chunks = 0; chunks < 10000 && offset + 8 <= file_size; ++chunks) {
    unsigned char ch[8];
    if (read(offset, ch, 8) != 8) break;
    const std::int64_t size = get_u32(ch + 4, big);
    const std::string where = fmt::format("byte {}", offset);
    if (std::memcmp(ch, "fmt ", 4) == 0) {
      if (size < 16) throw format_error(file, where, fmt::format("expected a fmt chunk of >= 16 bytes, got {}", size));
      unsigned char f[16];
      if (read(offset + 8, f, 16) != 16) throw format_error(file, where, "fmt chunk truncated");
      info.channels = get_u16(f + 2, big);
      const std::uint32_t rate = get_u32(f + 4, big);
      block_align = get_u16(f + 12, big);
      info.bits_per_sample = get_u16(f + 14, big);
      // Each field's own offset: bytes 2, 4 and 12 of the chunk's body.
      auto bad_field = [&](std::int64_t at, const std::string& what) {
        return format_error(file, fmt::format("byte {}", offset + 8 + at),
                            fmt::format("the fmt chunk at byte {} gives {}", offset, what));
      };
      if (info.channels == 0) throw bad_field(2, "0 channels (expected at least 1)");
      if (rate == 0) throw bad_field(4, "a sample rate of 0 Hz (expected a positive rate)");
      if (rate > static_cast<std::uint32_t>(std::numeric_limits<int>::max()))
        throw bad_field(4, fmt::format("a sample rate of {} Hz (expected at most {})", rate, std::numeric_limits<int>::max()));
      if (block_align == 0) throw bad_field(12, "a block size of 0 bytes (expected at least 1)");
      info.sample_rate_hz = static_cast<int>(rate);
      have_fmt = true;
    } else if (std::memcmp(ch, "data", 4) == 0) {
      if (!have_fmt) throw format_error(file, where, "data chunk before the fmt chunk");
      const std::int64_t available = file_size - (offset + 8);
      const std::int64_t bytes = std::min<std::int64_t>(size, available);
      info.frames = bytes / block_align;
      return info;
    }
    offset += 8 + size + (size & 1);
  }
  throw format_error(file, "", have_fmt ? "expected a 'data' chunk, found none" : "expected a 'fmt ' chunk, found none");
}

// pread over an open file.
ReadAt fd_reader(int fd, const std::string& file) {
  return [fd, file](std::int64_t offset, unsigned char* out, std::size_t n) -> std::size_t {
    return offset < 0 ? 0 : read_at(fd, out, n, static_cast<std::uint64_t>(offset), file);
  };
}

// ReadAt over bytes in memory.
ReadAt memory_reader(std::string_view bytes) {
  return [bytes](std::int64_t offset, unsigned char* out, std::size_t n) -> std::size_t {
    if (offset < 0 || static_cast<std::size_t>(offset) >= bytes.size()) return 0;
    const std::size_t k = std::min(n, bytes.size() - static_cast<std::size_t>(offset));
    std::memcpy(out, bytes.data() + offset, k);
    return k;
  };
}

// libsndfile refused a file (`libsndfile_reason`), or opened it with a rate
// or channel count that is not positive (`libsndfile_reason` empty): for a
// RIFF/RIFX file, the header walk names the field and its byte offset, which
// libsndfile's own reason ("SF_INFO struct incomplete") does not. Throws
// FormatError; returns when the walk finds nothing wrong.
void explain_refused_header(const ReadAt& read, std::int64_t file_size, const std::string& file,
                            const std::string& libsndfile_reason) {
  unsigned char magic[4];
  if (read(0, magic, 4) != 4) return;
  if (std::memcmp(magic, "RIFF", 4) != 0 && std::memcmp(magic, "RIFX", 4) != 0) return;
  try {
    walk_wav_header(read, file_size, file);
  } catch (const FormatError& e) {
    if (libsndfile_reason.empty()) throw;
    throw FormatError(fmt::format("{} (libsndfile: {})", e.what(), libsndfile_reason));
  }
}

constexpr int kMaxChannels = 1024;

// Decodes every frame as float. `byte_budget` bounds what a lying header can
// make us reserve; reading itself stops where the data ends.
Audio decode(SNDFILE* file, const SF_INFO& info, const std::string& name, std::int64_t byte_budget) {
  if (info.channels < 1 || info.channels > kMaxChannels) {
    throw format_error(name, "header", fmt::format("{} channels (expected 1 to {})", info.channels, kMaxChannels));
  }
  if (info.samplerate < 1) throw format_error(name, "header", fmt::format("sample rate {} Hz", info.samplerate));
  Audio audio;
  audio.sample_rate_hz = info.samplerate;
  audio.channels = info.channels;
  // A reservation hint only, never trusting the header's frame count: at most
  // two samples per byte of file and 2^26 samples; reading grows past it.
  const std::int64_t header_samples =
      info.frames > 0 && info.frames < (std::int64_t{1} << 40) ? info.frames * info.channels : 0;
  audio.samples.reserve(static_cast<std::size_t>(
      std::min({header_samples, byte_budget * 2, std::int64_t{1} << 26})));
  sf_command(file, SFC_SET_NORM_FLOAT, nullptr, SF_TRUE);
  // About 256 KiB of floats per read, whatever the channel count.
  const sf_count_t kChunk = std::max(1, 65536 / info.channels);
  std::vector<float> chunk(static_cast<std::size_t>(kChunk) * static_cast<std::size_t>(info.channels));
  for (;;) {
    const sf_count_t got = sf_readf_float(file, chunk.data(), kChunk);
    if (got <= 0) break;
    const auto n = static_cast<std::size_t>(got) * static_cast<std::size_t>(info.channels);
    for (std::size_t i = 0; i < n; ++i) {
      if (!std::isfinite(chunk[i])) {
        throw format_error(name, fmt::format("frame {}", audio.samples.size() / info.channels + i / info.channels),
                           "a sample that is not a finite number");
      }
    }
    audio.samples.insert(audio.samples.end(), chunk.begin(), chunk.begin() + static_cast<std::ptrdiff_t>(n));
    if (static_cast<std::int64_t>(audio.samples.size()) > byte_budget * 64 + (std::int64_t{1} << 20)) {
      throw format_error(name, "", "decodes to far more samples than the file's size allows");
    }
  }
  if (sf_error(file) != SF_ERR_NO_ERROR) throw format_error(name, "", fmt::format("libsndfile: {}", sf_strerror(file)));
  return audio;
}

}  // namespace

Audio parse_wav(std::string_view bytes, const std::string& name) {
  MemoryFile mem;
  mem.in = bytes;
  SF_VIRTUAL_IO io = memory_io();
  SF_INFO info{};
  SndfilePtr file(sf_open_virtual(&io, SFM_READ, &info, &mem));
  const std::string refused = file ? "" : sf_strerror(nullptr);
  if (!file || info.samplerate < 1 || info.channels < 1)
    explain_refused_header(memory_reader(bytes), static_cast<std::int64_t>(bytes.size()), name, refused);
  if (!file) throw format_error(name, "", fmt::format("not a readable audio file (libsndfile: {})", refused));
  return decode(file.get(), info, name, static_cast<std::int64_t>(bytes.size()));
}

Audio read_wav(const std::filesystem::path& path) {
  const std::string name = path.string();
  const InputFile f = open_input_file(path);  // a FIFO or a device is refused here, before a read
  const auto size = static_cast<std::int64_t>(f.size_bytes());
  DescriptorFile df{f.fd(), static_cast<sf_count_t>(size)};
  SF_VIRTUAL_IO io = descriptor_io();
  SF_INFO info{};
  SndfilePtr file(sf_open_virtual(&io, SFM_READ, &info, &df));
  if (df.read_errno != 0) throw IoError(fmt::format("{}: read failed: {}", name, std::strerror(df.read_errno)));
  const std::string refused = file ? "" : sf_strerror(nullptr);
  if (!file || info.samplerate < 1 || info.channels < 1)
    explain_refused_header(fd_reader(f.fd(), name), size, name, refused);
  if (!file) throw format_error(name, "", fmt::format("not a readable audio file (libsndfile: {})", refused));
  Audio audio = decode(file.get(), info, name, size);
  if (df.read_errno != 0) throw IoError(fmt::format("{}: read failed: {}", name, std::strerror(df.read_errno)));
  return audio;
}

Audio to_mono(const Audio& audio) {
  TB_CHECK(audio.channels >= 1, ShapeError, "to_mono: {} channels", audio.channels);
  if (audio.channels == 1) return audio;
  Audio out;
  out.sample_rate_hz = audio.sample_rate_hz;
  out.channels = 1;
  const auto frames = static_cast<std::size_t>(audio.frames());
  const auto c = static_cast<std::size_t>(audio.channels);
  out.samples.resize(frames);
  for (std::size_t t = 0; t < frames; ++t) {
    double sum = 0.0;
    for (std::size_t k = 0; k < c; ++k) sum += audio.samples[t * c + k];
    out.samples[t] = static_cast<float>(sum / static_cast<double>(c));
  }
  return out;
}

Audio resample(const Audio& audio, int sample_rate_hz) {
  if (audio.sample_rate_hz <= 0 || sample_rate_hz <= 0) {
    throw FormatError(fmt::format("resample: bad rates {} Hz -> {} Hz", audio.sample_rate_hz, sample_rate_hz));
  }
  TB_CHECK(audio.channels >= 1, ShapeError, "resample: {} channels", audio.channels);
  if (audio.sample_rate_hz == sample_rate_hz) return audio;
  const double ratio = static_cast<double>(sample_rate_hz) / audio.sample_rate_hz;
  if (!src_is_valid_ratio(ratio)) {
    throw FormatError(fmt::format("resample: ratio {} Hz -> {} Hz is beyond libsamplerate's 1/256..256", audio.sample_rate_hz,
                                  sample_rate_hz));
  }
  Audio out;
  out.sample_rate_hz = sample_rate_hz;
  out.channels = audio.channels;
  const auto in_frames = audio.frames();
  if (in_frames == 0) return out;
  const auto out_capacity = static_cast<std::int64_t>(std::ceil(static_cast<double>(in_frames) * ratio)) + 16;
  out.samples.resize(static_cast<std::size_t>(out_capacity) * static_cast<std::size_t>(audio.channels));
  SRC_DATA data{};
  data.data_in = audio.samples.data();
  data.input_frames = static_cast<long>(in_frames);
  data.data_out = out.samples.data();
  data.output_frames = static_cast<long>(out_capacity);
  data.src_ratio = ratio;
  data.end_of_input = 1;
  const int err = src_simple(&data, SRC_SINC_BEST_QUALITY, audio.channels);
  if (err != 0) throw FormatError(fmt::format("resample: libsamplerate: {}", src_strerror(err)));
  out.samples.resize(static_cast<std::size_t>(data.output_frames_gen) * static_cast<std::size_t>(audio.channels));
  return out;
}

float peak(const Audio& audio) {
  float p = 0.0f;
  for (float x : audio.samples) p = std::max(p, std::fabs(x));
  return p;
}

void peak_normalise(Audio& audio, float target) {
  const float p = peak(audio);
  if (p <= 0.0f) return;
  const double scale = static_cast<double>(target) / p;
  for (float& x : audio.samples) x = static_cast<float>(x * scale);
}

std::string encode_wav(const Audio& audio, WavEncoding encoding, const std::string& name) {
  TB_CHECK(audio.channels >= 1 && audio.channels <= kMaxChannels, ShapeError, "{}: {} channels", name, audio.channels);
  TB_CHECK(audio.sample_rate_hz > 0, ShapeError, "{}: sample rate {} Hz", name, audio.sample_rate_hz);
  TB_CHECK(audio.samples.size() % static_cast<std::size_t>(audio.channels) == 0, ShapeError,
           "{}: {} samples is not a whole number of {}-channel frames", name, audio.samples.size(), audio.channels);
  int subtype = SF_FORMAT_PCM_16;
  switch (encoding) {
    case WavEncoding::kPcm16: subtype = SF_FORMAT_PCM_16; break;
    case WavEncoding::kFloat32: subtype = SF_FORMAT_FLOAT; break;
    case WavEncoding::kPcm24: subtype = SF_FORMAT_PCM_24; break;
    case WavEncoding::kPcm32: subtype = SF_FORMAT_PCM_32; break;
  }
  SF_INFO info{};
  info.samplerate = audio.sample_rate_hz;
  info.channels = audio.channels;
  info.format = SF_FORMAT_WAV | subtype;
  MemoryFile mem;
  mem.writing = true;
  SF_VIRTUAL_IO io = memory_io();
  SndfilePtr file(sf_open_virtual(&io, SFM_WRITE, &info, &mem));
  if (!file) throw IoError(fmt::format("{}: libsndfile cannot write: {}", name, sf_strerror(nullptr)));
  sf_command(file.get(), SFC_SET_CLIPPING, nullptr, SF_TRUE);
  const sf_count_t frames = audio.frames();
  if (sf_writef_float(file.get(), audio.samples.data(), frames) != frames) {
    throw IoError(fmt::format("{}: libsndfile write failed: {}", name, sf_strerror(file.get())));
  }
  file.reset();  // finalises the header
  return std::move(mem.out);
}

void write_wav(const std::filesystem::path& path, const Audio& audio, WavEncoding encoding) {
  // Encoded in memory, then written through a temporary file and a rename.
  write_file_atomic(path, encode_wav(audio, encoding, path.string()));
}

const char* sndfile_version() { return sf_version_string(); }
const char* samplerate_version() { return src_get_version(); }

nlohmann::json inspect_wav(const std::filesystem::path& path) {
  const Audio a = read_wav(path);
  return nlohmann::json{{"format", "wav"},
                        {"sample_rate", a.sample_rate_hz},
                        {"channels", a.channels},
                        {"frames", a.frames()},
                        {"peak", peak(a)}};
}


WavInfo read_wav_info(const std::filesystem::path& path) {
  const std::string file = path.string();
  const InputFile f = open_input_file(path);
  return walk_wav_header(fd_reader(f.fd(), file), static_cast<std::int64_t>(f.size_bytes()), file);
}

WavInfo parse_wav_info(std::string_view bytes, const std::string& name) {
  return walk_wav_header(memory_reader(bytes), static_cast<std::int64_t>(bytes.size()), name);
}

}  // namespace tb
