// The image codec's format backends: one encoder and one hostile-input decoder per library
// (libpng simplified API, libwebp, libavif with libaom, libjxl, libturbojpeg). Every decoder
// reads the bitstream's own dimensions first and refuses any that differ from the layout before
// pixels are decoded into the caller's buffer; every library failure becomes a kCorrupt / kIo
// Error. See image_codec.hpp.
#include <avif/avif.h>
#include <jxl/decode.h>
#include <jxl/encode.h>
#include <jxl/thread_parallel_runner.h>
#include <png.h>
#include <turbojpeg.h>
#include <webp/decode.h>
#include <webp/encode.h>

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <memory>
#include <mutex>

#include <fmt/format.h>

#include "core/threads.hpp"
#include "image_codec.hpp"
#include "voxdag/image_codec.hpp"
#include "voxdag/png.hpp"

namespace voxdag {
namespace {

std::atomic<bool> g_library_diagnostics{false};

// libjxl's diagnostics. The Debian build of libjxl prints a JXL_FAILURE trace to stderr for every
// check a rejected stream fails, and its API has no log hook (JxlDecoder and JxlEncoder take a
// memory manager and a parallel runner, nothing for messages). So while a JPEG XL call runs, the
// process's stderr (fd 2) points at /dev/null, unless set_codec_library_diagnostics(true): other
// threads' stderr output in that window is lost too. The other libraries need nothing of the
// kind: libpng's simplified API, libwebp and TurboJPEG return their messages, and libavif
// collects its own in the encoder's and decoder's `diag` (copied into our errors below), so only
// the JPEG XL calls are wrapped. Nested and concurrent guards share one redirection (a count
// under a mutex); the last one out restores fd 2.
class QuietStderr {
 public:
  QuietStderr() : active_(!g_library_diagnostics.load()) {
    if (!active_) return;
    std::lock_guard lock(mutex());
    if (state().users++ > 0) return;
    std::fflush(stderr);
    const int null = ::open("/dev/null", O_WRONLY | O_CLOEXEC);
    state().saved = null >= 0 ? ::fcntl(2, F_DUPFD_CLOEXEC, 3) : -1;
    if (state().saved >= 0) ::dup2(null, 2);
    if (null >= 0) ::close(null);
  }
  ~QuietStderr() {
    if (!active_) return;
    std::lock_guard lock(mutex());
    if (--state().users > 0) return;
    std::fflush(stderr);
    if (state().saved >= 0) {
      ::dup2(state().saved, 2);
      ::close(state().saved);
      state().saved = -1;
    }
  }
  QuietStderr(const QuietStderr&) = delete;
  QuietStderr& operator=(const QuietStderr&) = delete;

 private:
  struct State {
    int users = 0, saved = -1;
  };
  bool active_;
  static std::mutex& mutex() {
    static std::mutex m;
    return m;
  }
  static State& state() {
    static State s;
    return s;
  }
};

// libavif's own diagnostics (avifDiagnostics::error), appended to a message when it holds any.
std::string avif_detail(const avifDiagnostics& d) {
  return d.error[0] ? fmt::format(" ({})", d.error) : std::string();
}

// Threads the libraries may use: the caller's thread bound (BuildSettings::threads, a scoped
// arena: core/threads.hpp).
int library_threads() {
  return std::clamp(detail::current_thread_bound(), 1, 64);
}

const std::uint8_t* bytes_of(std::span<const Rgb8> image) {
  return reinterpret_cast<const std::uint8_t*>(image.data());
}
std::uint8_t* bytes_of(std::span<Rgb8> image) {
  return reinterpret_cast<std::uint8_t*>(image.data());
}

tl::unexpected<Error> size_mismatch(std::string_view format, std::uint64_t w, std::uint64_t h,
                                    ImageLayout l) {
  return fail(ErrorCode::kCorrupt,
              fmt::format("image colors: the {} bitstream is {}x{} pixels, the layout {}x{}",
                          format, w, h, l.width, l.height));
}

// ---- PNG ---------------------------------------------------------------------------------------

Result<void> encode_png_bits(std::span<const Rgb8> image, ImageLayout l,
                             std::vector<std::uint8_t>& out) {
  auto png = encode_png_rgb(image, l.width, l.height);  // voxdag/png.hpp, the one PNG writer
  if (!png) return fail(ErrorCode::kIo, fmt::format("png encoder: {}", png.error().message));
  out = std::move(*png);
  return {};
}

Result<void> decode_png_bits(std::span<const std::uint8_t> bits, ImageLayout l,
                             std::span<Rgb8> image) {
  png_image img{};
  img.version = PNG_IMAGE_VERSION;
  if (!png_image_begin_read_from_memory(&img, bits.data(), bits.size())) {
    return fail(ErrorCode::kCorrupt, fmt::format("image colors: png: {}", img.message));
  }
  if (img.width != l.width || img.height != l.height) {
    const auto w = img.width, h = img.height;
    png_image_free(&img);
    return size_mismatch("png", w, h, l);
  }
  img.format = PNG_FORMAT_RGB;
  if (!png_image_finish_read(&img, nullptr, bytes_of(image), 0, nullptr)) {
    std::string msg = img.message;
    png_image_free(&img);
    return fail(ErrorCode::kCorrupt, fmt::format("image colors: png: {}", msg));
  }
  return {};
}

// ---- WebP --------------------------------------------------------------------------------------

Result<void> encode_webp_bits(std::span<const Rgb8> image, ImageLayout l, const ImageOptions& o,
                              std::vector<std::uint8_t>& out) {
  if (l.width > WEBP_MAX_DIMENSION || l.height > WEBP_MAX_DIMENSION) {
    return fail(ErrorCode::kInvalidArgument,
                fmt::format("codec image: webp holds at most {} pixels per side, the layout is "
                            "{}x{}; use avif, jxl or png",
                            WEBP_MAX_DIMENSION, l.width, l.height));
  }
  WebPConfig config;
  if (!WebPConfigInit(&config)) return fail(ErrorCode::kIo, "webp encoder: version mismatch");
  config.lossless = o.lossless ? 1 : 0;
  config.quality = o.lossless ? 75.0f : static_cast<float>(o.quality);
  config.method = o.effort >= 0 ? o.effort : 4;
  config.thread_level = library_threads() > 1 ? 1 : 0;
  WebPPicture pic;
  if (!WebPPictureInit(&pic)) return fail(ErrorCode::kIo, "webp encoder: version mismatch");
  pic.use_argb = o.lossless ? 1 : 0;
  pic.width = static_cast<int>(l.width);
  pic.height = static_cast<int>(l.height);
  WebPMemoryWriter writer;
  WebPMemoryWriterInit(&writer);
  pic.writer = WebPMemoryWrite;
  pic.custom_ptr = &writer;
  const bool ok = WebPPictureImportRGB(&pic, bytes_of(image), static_cast<int>(3 * l.width)) &&
                  WebPEncode(&config, &pic);
  const int err = pic.error_code;
  WebPPictureFree(&pic);
  if (ok) out.assign(writer.mem, writer.mem + writer.size);
  WebPMemoryWriterClear(&writer);
  if (!ok) return fail(ErrorCode::kIo, fmt::format("webp encoder failed (error {})", err));
  return {};
}

Result<void> decode_webp_bits(std::span<const std::uint8_t> bits, ImageLayout l,
                              std::span<Rgb8> image) {
  int w = 0, h = 0;
  if (!WebPGetInfo(bits.data(), bits.size(), &w, &h)) {
    return fail(ErrorCode::kCorrupt, "image colors: not a valid webp bitstream");
  }
  if (std::uint32_t(w) != l.width || std::uint32_t(h) != l.height) {
    return size_mismatch("webp", w, h, l);
  }
  if (!WebPDecodeRGBInto(bits.data(), bits.size(), bytes_of(image), 3 * image.size(),
                         static_cast<int>(3 * l.width))) {
    return fail(ErrorCode::kCorrupt, "image colors: the webp decoder failed");
  }
  return {};
}

// ---- AVIF --------------------------------------------------------------------------------------

struct AvifDeleter {
  void operator()(avifImage* p) const { avifImageDestroy(p); }
  void operator()(avifEncoder* p) const { avifEncoderDestroy(p); }
  void operator()(avifDecoder* p) const { avifDecoderDestroy(p); }
};

// Quality 0-100 to the AV1 quantizer 63-0 (libavif 0.11 has no quality field).
int avif_quantizer(int quality) {
  return static_cast<int>(std::lround((100 - quality) * 63.0 / 100.0));
}

Result<void> encode_avif_bits(std::span<const Rgb8> image, ImageLayout l, const ImageOptions& o,
                              std::vector<std::uint8_t>& out) {
  std::unique_ptr<avifImage, AvifDeleter> img(
      avifImageCreate(l.width, l.height, 8, AVIF_PIXEL_FORMAT_YUV444));
  std::unique_ptr<avifEncoder, AvifDeleter> enc(avifEncoderCreate());
  if (!img || !enc) return fail(ErrorCode::kIo, "avif encoder: out of memory");
  avifRGBImage rgb;
  avifRGBImageSetDefaults(&rgb, img.get());
  rgb.format = AVIF_RGB_FORMAT_RGB;
  rgb.depth = 8;
  rgb.pixels = const_cast<std::uint8_t*>(bytes_of(image));
  rgb.rowBytes = 3 * l.width;
  if (avifResult r = avifImageRGBToYUV(img.get(), &rgb); r != AVIF_RESULT_OK) {
    return fail(ErrorCode::kIo, fmt::format("avif encoder: {}", avifResultToString(r)));
  }
  enc->codecChoice = AVIF_CODEC_CHOICE_AUTO;
  enc->maxThreads = library_threads();
  enc->speed = o.effort >= 0 ? o.effort : 6;
  enc->minQuantizer = enc->maxQuantizer = avif_quantizer(o.quality);
  avifRWData data = AVIF_DATA_EMPTY;
  if (avifResult r = avifEncoderWrite(enc.get(), img.get(), &data); r != AVIF_RESULT_OK) {
    avifRWDataFree(&data);
    return fail(ErrorCode::kIo,
                fmt::format("avif encoder: {}{}", avifResultToString(r), avif_detail(enc->diag)));
  }
  out.assign(data.data, data.data + data.size);
  avifRWDataFree(&data);
  return {};
}

Result<void> decode_avif_bits(std::span<const std::uint8_t> bits, ImageLayout l,
                              std::span<Rgb8> image) {
  std::unique_ptr<avifDecoder, AvifDeleter> dec(avifDecoderCreate());
  if (!dec) return fail(ErrorCode::kIo, "avif decoder: out of memory");
  dec->maxThreads = library_threads();
  dec->imageSizeLimit = std::max<std::uint32_t>(1, l.width * l.height);
  dec->imageDimensionLimit = std::max(l.width, l.height);
  auto failed = [&](avifResult r) {
    return fail(ErrorCode::kCorrupt, fmt::format("image colors: avif: {}{}", avifResultToString(r),
                                                 avif_detail(dec->diag)));
  };
  if (avifResult r = avifDecoderSetIOMemory(dec.get(), bits.data(), bits.size());
      r != AVIF_RESULT_OK)
    return failed(r);
  if (avifResult r = avifDecoderParse(dec.get()); r != AVIF_RESULT_OK) return failed(r);
  if (dec->image->width != l.width || dec->image->height != l.height) {
    return size_mismatch("avif", dec->image->width, dec->image->height, l);
  }
  if (avifResult r = avifDecoderNextImage(dec.get()); r != AVIF_RESULT_OK) return failed(r);
  if (dec->image->width != l.width || dec->image->height != l.height) {
    return size_mismatch("avif", dec->image->width, dec->image->height, l);
  }
  avifRGBImage rgb;
  avifRGBImageSetDefaults(&rgb, dec->image);
  rgb.format = AVIF_RGB_FORMAT_RGB;
  rgb.depth = 8;
  rgb.pixels = bytes_of(image);
  rgb.rowBytes = 3 * l.width;
  if (avifResult r = avifImageYUVToRGB(dec->image, &rgb); r != AVIF_RESULT_OK) return failed(r);
  return {};
}

// ---- JPEG XL -----------------------------------------------------------------------------------

struct JxlDeleter {
  void operator()(JxlEncoder* p) const { JxlEncoderDestroy(p); }
  void operator()(JxlDecoder* p) const { JxlDecoderDestroy(p); }
};
struct JxlRunnerDeleter {
  void operator()(void* p) const { JxlThreadParallelRunnerDestroy(p); }
};

// cjxl's quality-to-distance mapping (q 100 = distance 0.1, q 90 = 1.0, q 30 = 6.4), capped at
// libjxl's largest distance, 25 (q below about 7).
float jxl_distance(int q) {
  if (q >= 30) return 0.1f + static_cast<float>(100 - q) * 0.09f;
  return static_cast<float>(std::min(25.0, 6.4 + std::pow(2.5, (30 - q) / 5.0) / 6.25));
}

constexpr JxlPixelFormat kJxlRgb8{3, JXL_TYPE_UINT8, JXL_NATIVE_ENDIAN, 0};

Result<void> encode_jxl_bits(std::span<const Rgb8> image, ImageLayout l, const ImageOptions& o,
                             std::vector<std::uint8_t>& out) {
  const QuietStderr quiet;  // no log hook in libjxl: see QuietStderr
  std::unique_ptr<JxlEncoder, JxlDeleter> enc(JxlEncoderCreate(nullptr));
  std::unique_ptr<void, JxlRunnerDeleter> runner(
      JxlThreadParallelRunnerCreate(nullptr, static_cast<std::size_t>(library_threads())));
  if (!enc || !runner) return fail(ErrorCode::kIo, "jxl encoder: out of memory");
  auto failed = [](std::string_view what) {
    return fail(ErrorCode::kIo, fmt::format("jxl encoder: {} failed", what));
  };
  if (JxlEncoderSetParallelRunner(enc.get(), JxlThreadParallelRunner, runner.get()) !=
      JXL_ENC_SUCCESS)
    return failed("parallel runner");
  JxlBasicInfo info;
  JxlEncoderInitBasicInfo(&info);
  info.xsize = l.width;
  info.ysize = l.height;
  info.bits_per_sample = 8;
  info.num_color_channels = 3;
  info.uses_original_profile = o.lossless ? JXL_TRUE : JXL_FALSE;
  if (JxlEncoderSetBasicInfo(enc.get(), &info) != JXL_ENC_SUCCESS) return failed("basic info");
  JxlColorEncoding color;
  JxlColorEncodingSetToSRGB(&color, JXL_FALSE);
  if (JxlEncoderSetColorEncoding(enc.get(), &color) != JXL_ENC_SUCCESS)
    return failed("color encoding");
  JxlEncoderFrameSettings* fs = JxlEncoderFrameSettingsCreate(enc.get(), nullptr);
  if (!fs) return failed("frame settings");
  if (o.lossless) {
    if (JxlEncoderSetFrameLossless(fs, JXL_TRUE) != JXL_ENC_SUCCESS) return failed("lossless");
  } else if (JxlEncoderSetFrameDistance(fs, jxl_distance(o.quality)) != JXL_ENC_SUCCESS) {
    return failed("distance");
  }
  if (JxlEncoderFrameSettingsSetOption(fs, JXL_ENC_FRAME_SETTING_EFFORT,
                                       o.effort >= 0 ? o.effort : 7) != JXL_ENC_SUCCESS)
    return failed("effort");
  if (JxlEncoderAddImageFrame(fs, &kJxlRgb8, bytes_of(image), 3 * image.size()) != JXL_ENC_SUCCESS)
    return failed("adding the image");
  JxlEncoderCloseInput(enc.get());
  out.resize(std::max<std::size_t>(4096, image.size()));
  std::uint8_t* next = out.data();
  std::size_t avail = out.size();
  for (;;) {
    const JxlEncoderStatus s = JxlEncoderProcessOutput(enc.get(), &next, &avail);
    if (s == JXL_ENC_SUCCESS) break;
    if (s != JXL_ENC_NEED_MORE_OUTPUT) return failed("encoding");
    const std::size_t used = static_cast<std::size_t>(next - out.data());
    out.resize(2 * out.size());
    next = out.data() + used;
    avail = out.size() - used;
  }
  out.resize(static_cast<std::size_t>(next - out.data()));
  return {};
}

Result<void> decode_jxl_bits(std::span<const std::uint8_t> bits, ImageLayout l,
                             std::span<Rgb8> image) {
  const QuietStderr quiet;  // no log hook in libjxl: see QuietStderr
  std::unique_ptr<JxlDecoder, JxlDeleter> dec(JxlDecoderCreate(nullptr));
  std::unique_ptr<void, JxlRunnerDeleter> runner(
      JxlThreadParallelRunnerCreate(nullptr, static_cast<std::size_t>(library_threads())));
  if (!dec || !runner) return fail(ErrorCode::kIo, "jxl decoder: out of memory");
  auto corrupt = [](std::string_view what) {
    return fail(ErrorCode::kCorrupt, fmt::format("image colors: jxl: {}", what));
  };
  if (JxlDecoderSetParallelRunner(dec.get(), JxlThreadParallelRunner, runner.get()) !=
          JXL_DEC_SUCCESS ||
      JxlDecoderSubscribeEvents(dec.get(), JXL_DEC_BASIC_INFO | JXL_DEC_FULL_IMAGE) !=
          JXL_DEC_SUCCESS ||
      JxlDecoderSetKeepOrientation(dec.get(), JXL_TRUE) != JXL_DEC_SUCCESS ||
      JxlDecoderSetInput(dec.get(), bits.data(), bits.size()) != JXL_DEC_SUCCESS) {
    return corrupt("decoder setup failed");
  }
  JxlDecoderCloseInput(dec.get());
  bool have_info = false;
  for (;;) {
    const JxlDecoderStatus s = JxlDecoderProcessInput(dec.get());
    if (s == JXL_DEC_ERROR) return corrupt("the decoder reports an error");
    if (s == JXL_DEC_NEED_MORE_INPUT) return corrupt("the bitstream ends early");
    if (s == JXL_DEC_SUCCESS) return corrupt("the bitstream holds no image");
    if (s == JXL_DEC_BASIC_INFO) {
      JxlBasicInfo info;
      if (JxlDecoderGetBasicInfo(dec.get(), &info) != JXL_DEC_SUCCESS)
        return corrupt("no basic info");
      if (info.xsize != l.width || info.ysize != l.height)
        return size_mismatch("jxl", info.xsize, info.ysize, l);
      have_info = true;
    } else if (s == JXL_DEC_NEED_IMAGE_OUT_BUFFER) {
      std::size_t size = 0;
      if (!have_info ||
          JxlDecoderImageOutBufferSize(dec.get(), &kJxlRgb8, &size) != JXL_DEC_SUCCESS ||
          size != 3 * image.size()) {
        return corrupt("unexpected output buffer size");
      }
      if (JxlDecoderSetImageOutBuffer(dec.get(), &kJxlRgb8, bytes_of(image), size) !=
          JXL_DEC_SUCCESS)
        return corrupt("output buffer refused");
    } else if (s == JXL_DEC_FULL_IMAGE) {
      return {};  // the first frame is the image; anything after it is ignored
    } else {
      return corrupt(fmt::format("unexpected decoder event {}", static_cast<int>(s)));
    }
  }
}

// ---- JPEG --------------------------------------------------------------------------------------

struct TjDeleter {
  void operator()(void* h) const { tjDestroy(h); }
};

Result<void> encode_jpeg_bits(std::span<const Rgb8> image, ImageLayout l, const ImageOptions& o,
                              std::vector<std::uint8_t>& out) {
  if (l.width > 65535 || l.height > 65535) {
    return fail(ErrorCode::kInvalidArgument,
                fmt::format("codec image: jpeg holds at most 65535 pixels per side, the layout "
                            "is {}x{}",
                            l.width, l.height));
  }
  std::unique_ptr<void, TjDeleter> tj(tjInitCompress());
  if (!tj) return fail(ErrorCode::kIo, "jpeg encoder: initialization failed");
  unsigned char* buf = nullptr;
  unsigned long size = 0;
  const int rc = tjCompress2(tj.get(), bytes_of(image), static_cast<int>(l.width), 0,
                             static_cast<int>(l.height), TJPF_RGB, &buf, &size, TJSAMP_444,
                             std::max(1, o.quality), TJFLAG_ACCURATEDCT);
  if (rc != 0) {
    tjFree(buf);
    return fail(ErrorCode::kIo, fmt::format("jpeg encoder: {}", tjGetErrorStr2(tj.get())));
  }
  out.assign(buf, buf + size);
  tjFree(buf);
  return {};
}

Result<void> decode_jpeg_bits(std::span<const std::uint8_t> bits, ImageLayout l,
                              std::span<Rgb8> image) {
  std::unique_ptr<void, TjDeleter> tj(tjInitDecompress());
  if (!tj) return fail(ErrorCode::kIo, "jpeg decoder: initialization failed");
  int w = 0, h = 0, subsamp = 0, colorspace = 0;
  if (tjDecompressHeader3(tj.get(), bits.data(), bits.size(), &w, &h, &subsamp, &colorspace) != 0) {
    return fail(ErrorCode::kCorrupt,
                fmt::format("image colors: jpeg: {}", tjGetErrorStr2(tj.get())));
  }
  if (std::uint32_t(w) != l.width || std::uint32_t(h) != l.height) {
    return size_mismatch("jpeg", w, h, l);
  }
  if (tjDecompress2(tj.get(), bits.data(), bits.size(), bytes_of(image), w, 0, h, TJPF_RGB,
                    TJFLAG_ACCURATEDCT | TJFLAG_STOPONWARNING | TJFLAG_LIMITSCANS) != 0) {
    return fail(ErrorCode::kCorrupt,
                fmt::format("image colors: jpeg: {}", tjGetErrorStr2(tj.get())));
  }
  return {};
}

}  // namespace

void set_codec_library_diagnostics(bool shown) {
  g_library_diagnostics.store(shown);
}

Result<void> encode_image_bitstream(std::span<const Rgb8> image, ImageLayout layout,
                                    const ImageOptions& options, std::vector<std::uint8_t>& out) {
  out.clear();
  switch (options.format) {
    case ImageFormat::kPng:
      return encode_png_bits(image, layout, out);
    case ImageFormat::kWebp:
      return encode_webp_bits(image, layout, options, out);
    case ImageFormat::kAvif:
      return encode_avif_bits(image, layout, options, out);
    case ImageFormat::kJxl:
      return encode_jxl_bits(image, layout, options, out);
    case ImageFormat::kJpeg:
      return encode_jpeg_bits(image, layout, options, out);
  }
  return fail(ErrorCode::kInvalidArgument, "codec image: unknown format");
}

Result<void> decode_image_bitstream(std::span<const std::uint8_t> bitstream, ImageFormat format,
                                    ImageLayout layout, std::span<Rgb8> image) {
  if (image.size() != std::uint64_t(layout.width) * layout.height) {
    return fail(ErrorCode::kInvalidArgument, "image colors: output buffer size differs");
  }
  switch (format) {
    case ImageFormat::kPng:
      return decode_png_bits(bitstream, layout, image);
    case ImageFormat::kWebp:
      return decode_webp_bits(bitstream, layout, image);
    case ImageFormat::kAvif:
      return decode_avif_bits(bitstream, layout, image);
    case ImageFormat::kJxl:
      return decode_jxl_bits(bitstream, layout, image);
    case ImageFormat::kJpeg:
      return decode_jpeg_bits(bitstream, layout, image);
  }
  return fail(ErrorCode::kCorrupt, "image colors: unknown format");
}

}  // namespace voxdag
