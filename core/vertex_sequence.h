#pragma once
// VertexSequence: T frames x V vertices x 3 coordinates, float32, row-major,
// in the dataset's own units, with a frame rate.
//
// One contiguous buffer of T x 3V floats: frame t, vertex v, axis a lives at
// data()[(t * V + v) * 3 + a]. The buffer is either owned or a read-only view
// of memory that something else keeps alive (an npy file read into a buffer); a
// view shares that owner, so the mapping lives as long as any view of it.
//
// Example:
//   VertexSequence s(2, 1, 30.0, "m");   // two frames of one vertex, zeros
//   s.mutable_data()[3] = 1.0f;          // frame 1, vertex 0, x
//   s.at(1, 0, 0) == 1.0f

#include <cstdint>
#include <memory>
#include <string>

#include <Eigen/Core>

namespace tb {

class VertexSequence {
 public:
  using RowMatrix = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
  using FrameMatrix = Eigen::Matrix<float, Eigen::Dynamic, 3, Eigen::RowMajor>;

  VertexSequence() = default;
  // Owned, zero-filled. Throws ShapeError on negative sizes or fps <= 0.
  VertexSequence(std::int64_t frames, std::int64_t vertices, double fps, std::string units);

  // A read-only view of frames * vertices * 3 floats at `data`, kept alive by
  // `owner` (which may be null when the caller guarantees the lifetime).
  static VertexSequence view(const float* data, std::int64_t frames, std::int64_t vertices,
                             double fps, std::string units, std::shared_ptr<const void> owner);

  std::int64_t frames() const { return frames_; }
  std::int64_t vertices() const { return vertices_; }
  double fps() const { return fps_; }
  double duration_s() const { return fps_ > 0 ? static_cast<double>(frames_) / fps_ : 0.0; }
  const std::string& units() const { return units_; }
  void set_units(std::string units) { units_ = std::move(units); }
  void set_fps(double fps);
  bool empty() const { return frames_ == 0; }
  bool is_view() const { return !owned_; }
  std::size_t size() const { return static_cast<std::size_t>(frames_ * vertices_ * 3); }

  const float* data() const { return data_; }
  // Throws ShapeError on a read-only view (copy() it first).
  float* mutable_data();

  float at(std::int64_t t, std::int64_t v, int axis) const {
    return data_[(t * vertices_ + v) * 3 + axis];
  }
  const float* frame_data(std::int64_t t) const { return data_ + t * vertices_ * 3; }

  // T x 3V.
  Eigen::Map<const RowMatrix> matrix() const;
  Eigen::Map<RowMatrix> mutable_matrix();
  // V x 3 for frame t.
  Eigen::Map<const FrameMatrix> frame(std::int64_t t) const;

  // Frames [begin, end): a view sharing this sequence's buffer.
  VertexSequence slice(std::int64_t begin, std::int64_t end) const;
  // Every `step`-th frame starting at 0 (60 fps to 30 fps is step 2), owned;
  // fps is divided by step.
  VertexSequence every_nth(std::int64_t step) const;
  // An owned deep copy.
  VertexSequence copy() const;

  // True when every coordinate is finite.
  bool all_finite() const;

 private:
  std::shared_ptr<const void> owner_;
  const float* data_ = nullptr;
  bool owned_ = false;
  std::int64_t frames_ = 0;
  std::int64_t vertices_ = 0;
  double fps_ = 0.0;
  std::string units_;
};

}  // namespace tb
