// PNG with libpng, JPEG with libjpeg (see image_codec.hpp). Both report errors by longjmp to
// the setjmp in the calling function; nothing with a destructor is created between the two.
#include "drivers/image_codec.hpp"

// clang-format off
#include <cstdio>  // jpeglib.h needs FILE
#include <jpeglib.h>
// clang-format on
#include <png.h>

#include <csetjmp>
#include <cstring>

namespace scooter::drivers {
namespace {

void set_error(std::string* error, const char* text) {
  if (error != nullptr) *error = text;
}

// ---- PNG ----

struct PngContext {
  char message[256] = "";
  // Writing: the output; reading: the input and how far it was read.
  std::vector<uint8_t>* out = nullptr;
  const uint8_t* in = nullptr;
  size_t in_size = 0;
  size_t in_pos = 0;
};

void png_on_error(png_structp png, png_const_charp text) {
  auto* c = static_cast<PngContext*>(png_get_error_ptr(png));
  std::snprintf(c->message, sizeof(c->message), "%s", text);
  png_longjmp(png, 1);
}

void png_on_warning(png_structp, png_const_charp) {}

void png_write_bytes(png_structp png, png_bytep data, png_size_t n) {
  auto* c = static_cast<PngContext*>(png_get_io_ptr(png));
  c->out->insert(c->out->end(), data, data + n);
}

void png_flush_nothing(png_structp) {}

void png_read_bytes(png_structp png, png_bytep data, png_size_t n) {
  auto* c = static_cast<PngContext*>(png_get_io_ptr(png));
  if (n > c->in_size - c->in_pos) png_error(png, "truncated PNG");
  std::memcpy(data, c->in + c->in_pos, n);
  c->in_pos += n;
}

// ---- JPEG ----

struct JpegError {
  jpeg_error_mgr manager;
  std::jmp_buf jump;
  char message[JMSG_LENGTH_MAX];
};

void jpeg_on_error(j_common_ptr info) {
  auto* e = reinterpret_cast<JpegError*>(info->err);
  (*info->err->format_message)(info, e->message);
  std::longjmp(e->jump, 1);
}

void jpeg_on_message(j_common_ptr) {}  // warnings (corrupt data the decoder got past)

}  // namespace

bool encode_png(const cv::Mat& image, int compression, std::vector<uint8_t>& out,
                std::string* error) {
  if (image.empty() || image.type() != CV_8UC1) {
    set_error(error, "expected a non-empty 8-bit grey image (CV_8UC1)");
    return false;
  }
  if (compression < 0 || compression > 9) {
    set_error(error, "PNG compression must be 0..9");
    return false;
  }
  out.clear();
  PngContext context;
  context.out = &out;
  png_structp png =
      png_create_write_struct(PNG_LIBPNG_VER_STRING, &context, png_on_error, png_on_warning);
  png_infop info = png != nullptr ? png_create_info_struct(png) : nullptr;
  if (info == nullptr) {
    png_destroy_write_struct(&png, nullptr);
    set_error(error, "libpng: out of memory");
    return false;
  }
  if (setjmp(png_jmpbuf(png))) {
    png_destroy_write_struct(&png, &info);
    set_error(error, context.message);
    return false;
  }
  png_set_write_fn(png, &context, png_write_bytes, png_flush_nothing);
  png_set_compression_level(png, compression);
  png_set_IHDR(png, info, static_cast<png_uint_32>(image.cols),
               static_cast<png_uint_32>(image.rows), 8, PNG_COLOR_TYPE_GRAY, PNG_INTERLACE_NONE,
               PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
  png_write_info(png, info);
  for (int r = 0; r < image.rows; ++r) png_write_row(png, image.ptr<uint8_t>(r));
  png_write_end(png, nullptr);
  png_destroy_write_struct(&png, &info);
  return true;
}

bool decode_png(std::span<const uint8_t> bytes, cv::Mat& out, std::string* error) {
  if (bytes.size() < 8 || png_sig_cmp(bytes.data(), 0, 8) != 0) {
    set_error(error, "not a PNG file (no PNG signature)");
    return false;
  }
  PngContext context;
  context.in = bytes.data();
  context.in_size = bytes.size();
  png_structp png =
      png_create_read_struct(PNG_LIBPNG_VER_STRING, &context, png_on_error, png_on_warning);
  png_infop info = png != nullptr ? png_create_info_struct(png) : nullptr;
  if (info == nullptr) {
    png_destroy_read_struct(&png, nullptr, nullptr);
    set_error(error, "libpng: out of memory");
    return false;
  }
  if (setjmp(png_jmpbuf(png))) {
    png_destroy_read_struct(&png, &info, nullptr);
    set_error(error, context.message);
    return false;
  }
  png_set_read_fn(png, &context, png_read_bytes);
  png_read_info(png, info);
  const png_uint_32 width = png_get_image_width(png, info);
  const png_uint_32 height = png_get_image_height(png, info);
  const int depth = png_get_bit_depth(png, info);
  const int type = png_get_color_type(png, info);
  if ((type & PNG_COLOR_MASK_COLOR) != 0) png_error(png, "a colour PNG: expected grey");
  if (width > (1u << 16) || height > (1u << 16)) png_error(png, "larger than 65536 pixels");
  if (depth < 8) png_set_expand_gray_1_2_4_to_8(png);
  if (depth == 16) png_set_strip_16(png);
  if ((type & PNG_COLOR_MASK_ALPHA) != 0) png_set_strip_alpha(png);
  const int passes = png_set_interlace_handling(png);
  png_read_update_info(png, info);
  if (png_get_rowbytes(png, info) != width) png_error(png, "unexpected row size");
  out.create(static_cast<int>(height), static_cast<int>(width), CV_8UC1);
  for (int pass = 0; pass < passes; ++pass) {
    for (int r = 0; r < out.rows; ++r) png_read_row(png, out.ptr<uint8_t>(r), nullptr);
  }
  png_read_end(png, nullptr);
  png_destroy_read_struct(&png, &info, nullptr);
  return true;
}

bool decode_jpeg(std::span<const uint8_t> bytes, cv::Mat& out, std::string* error) {
  if (bytes.size() < 4) {
    set_error(error, "not a JPEG (shorter than its markers)");
    return false;
  }
  jpeg_decompress_struct info{};
  JpegError e{};
  info.err = jpeg_std_error(&e.manager);
  e.manager.error_exit = jpeg_on_error;
  e.manager.output_message = jpeg_on_message;
  if (setjmp(e.jump)) {
    jpeg_destroy_decompress(&info);
    set_error(error, e.message);
    return false;
  }
  jpeg_create_decompress(&info);
  jpeg_mem_src(&info, bytes.data(), static_cast<unsigned long>(bytes.size()));
  jpeg_read_header(&info, TRUE);
  info.out_color_space = JCS_GRAYSCALE;
  jpeg_start_decompress(&info);
  out.create(static_cast<int>(info.output_height), static_cast<int>(info.output_width), CV_8UC1);
  while (info.output_scanline < info.output_height) {
    JSAMPROW row = out.ptr<uint8_t>(static_cast<int>(info.output_scanline));
    jpeg_read_scanlines(&info, &row, 1);
  }
  jpeg_finish_decompress(&info);
  jpeg_destroy_decompress(&info);
  return true;
}

}  // namespace scooter::drivers
