// PNG and JPEG for 8-bit grey images (the recorder's frames, their replay, MJPEG cameras),
// with libpng and libjpeg directly. OpenCV's imgcodecs does the same, but loading it loads
// some 140 shared libraries with it (GDAL, GDCM, poppler, ...): about 40 MB of scooterd's
// resident memory, 40 % of issue 8's budget, for three calls.
#pragma once

#include <cstdint>
#include <opencv2/core.hpp>
#include <span>
#include <string>
#include <vector>

namespace scooter::drivers {

// `image` (CV_8UC1, any stride) as a grey 8-bit PNG into `out` (replaced; its capacity is
// reused). compression: zlib level 0..9. False with the reason in *error (if given).
bool encode_png(const cv::Mat& image, int compression, std::vector<uint8_t>& out,
                std::string* error);

// A PNG as CV_8UC1 (grey of 1 to 16 bits, with or without alpha: scaled to 8 bits, alpha
// dropped); `out` is reused when it has the size already. False for a colour, truncated or
// corrupt image, with the reason in *error.
bool decode_png(std::span<const uint8_t> bytes, cv::Mat& out, std::string* error);

// A JPEG (a Motion-JPEG frame too: libjpeg-turbo supplies the standard Huffman tables such
// frames leave out) decoded to grey, CV_8UC1. False with the reason in *error.
bool decode_jpeg(std::span<const uint8_t> bytes, cv::Mat& out, std::string* error);

}  // namespace scooter::drivers
