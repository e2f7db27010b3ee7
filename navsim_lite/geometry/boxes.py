"""Oriented boxes on batched arrays: corners, ego footprints, separating-axis overlap, GEOS centroids.

Corner order is nuPlan's FL, RL, RR, FR (``BBCoordsIndex``); the ego coordinate array adds the centre at
index 4. Corners use nuPlan's ``translate_longitudinally_and_laterally`` arithmetic so that boundary cases
round the same way.
"""

from __future__ import annotations

import math

import numpy as np
from numba import carray, njit, types
from numba.extending import intrinsic

FRONT_LEFT, REAR_LEFT, REAR_RIGHT, FRONT_RIGHT, CENTER = range(5)
CORNER_NAMES = ("front_left", "rear_left", "rear_right", "front_right")
_HALF_PI = np.pi / 2.0
CONTACT_CHUNK = 8  # steps per bounding-box check of `first_box_contacts`


def box_corners(
    centers: np.ndarray, headings: np.ndarray, half_length, half_width, cos=None, sin=None
) -> np.ndarray:
    """Corners ``(..., 4, 2)`` (FL, RL, RR, FR) of boxes with centres ``(..., 2)`` and headings ``(...)``;
    the half extents are scalars or broadcast against ``headings``; ``cos`` and ``sin`` of the headings
    may be passed when already computed.

    nuPlan's corner is ``centre + ((lat * cos_lat) + (lon * cos))`` with lon = +-half length and lat =
    +-half width; negation is exact, so the four corners are centre +- S and centre +- D with S = A + B,
    D = A - B (A the lateral, B the longitudinal term), the same roundings in a quarter of the work."""
    headings = np.asarray(headings, dtype=np.float64)
    cos = np.cos(headings) if cos is None else cos
    sin = np.sin(headings) if sin is None else sin
    lateral = headings + _HALF_PI
    centers = np.asarray(centers, dtype=np.float64)
    parts = [centers[..., 0], centers[..., 1], cos, sin, np.cos(lateral), np.sin(lateral),
             np.asarray(half_length, dtype=np.float64), np.asarray(half_width, dtype=np.float64)]  # fmt: skip
    shape = np.broadcast_shapes(*(part.shape for part in parts))
    corners = np.empty((*shape, 4, 2), dtype=np.float64)
    # flat views where the layout allows (a column of a C-ordered box array is one stride apart): the
    # kernel reads strided inputs, so nothing is gathered into a contiguous copy first
    flat = [_flat(part, shape, 0) for part in parts]
    _corners_from_trig(*flat, corners.reshape(-1, 4, 2))
    return corners


@njit(cache=True)
def _corners_from_trig(centre_x, centre_y, cos, sin, cos_lat, sin_lat, half_length, half_width, out):
    """`box_corners`' arithmetic, box by box (the same float64 operations in the same order as the
    vectorised form, a fifth of its time: no temporaries, no strided writes)."""
    for i in range(len(centre_x)):
        _corners_into(out[i], centre_x[i], centre_y[i], cos[i], sin[i], cos_lat[i], sin_lat[i],
                      half_length[i], half_width[i])  # fmt: skip


@njit(cache=True)
def _corners_into(out, centre_x, centre_y, cos, sin, cos_lat, sin_lat, half_length, half_width):
    """One box's corners into ``out (4, 2)``: `box_corners`' float64 operations in its order."""
    for axis in range(2):
        centre = centre_x if axis == 0 else centre_y
        trig, trig_lat = (cos, cos_lat) if axis == 0 else (sin, sin_lat)
        across, along = half_width * trig_lat, half_length * trig
        total, difference = across + along, across - along
        out[FRONT_LEFT, axis] = centre + total
        out[REAR_LEFT, axis] = centre + difference
        out[REAR_RIGHT, axis] = centre - total
        out[FRONT_RIGHT, axis] = centre - difference


@intrinsic
def _float64_pointer(typingctx, address):
    """The float64 pointer at integer ``address`` (an array's data, `_address`)."""

    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], context.get_value_type(types.CPointer(types.float64)))

    return types.CPointer(types.float64)(types.int64), codegen


@njit(cache=True)
def _address(array) -> int:
    """The address of ``array``'s data (compiled: numpy's ``.ctypes.data`` costs 3 us, this 0.5)."""
    return array.ctypes.data


@njit(cache=True, inline="always")
def _scene_boxes(boxes, s: int):
    """Scene ``s``'s boxes ``(F, N_s, C)`` of ``boxes (S, 4)``, `LazyObjects.boxes` (address, F, N_s, C per
    scene): a view of that scene's own C-contiguous float64 array, which the store keeps alive."""
    return carray(_float64_pointer(boxes[s, 0]), (boxes[s, 1], boxes[s, 2], boxes[s, 3]))


@njit(cache=True, inline="always")
def _scene_of(object_start, o: int) -> int:
    """The scene of store object ``o`` (scene s holds ``object_start[s]:object_start[s + 1]``)."""
    return np.searchsorted(object_start, o, side="right") - 1


@njit(cache=True)
def _pick_pairs(boxes, object_start, pairs, picked, angles) -> None:
    """The boxes of ``pairs`` (flat indices ``o * F + f`` of store objects, in ascending order), each from
    its scene's boxes (`_scene_boxes`), into ``picked (M, 5)`` (x, y, heading, length, width) and their
    angles into ``angles (2, M)``: the heading (row 0) and the lateral angle, heading + pi / 2 (row 1), as
    `box_corners` takes them."""
    num_frames = boxes[0, 1]
    s = 0
    frame_boxes = _scene_boxes(boxes, s)
    for i in range(len(pairs)):
        o, f = divmod(pairs[i], num_frames)
        if o >= object_start[s + 1]:  # the pairs are in object order: a scene's come together
            s = _scene_of(object_start, o)
            frame_boxes = _scene_boxes(boxes, s)
        for k in range(5):
            picked[i, k] = frame_boxes[f, o - object_start[s], k]
        angles[0, i] = picked[i, 2]
        angles[1, i] = picked[i, 2] + _HALF_PI


@njit(cache=True)
def _store_corners(picked, cos, sin, corners, first, slot, pairs):
    """`corners_of_boxes` of boxes ``picked (M, 5)``, pairs ``(M,)`` (flat indices ``o * F + f``), into
    ``corners [first:first + M]``, each pair's slot set to its row + 1, given numpy's ``cos`` and ``sin`` ``(2,
    M)`` of their headings (row 0) and headings + pi / 2 (row 1)."""
    for i in range(len(picked)):
        box = picked[i]
        _corners_into(corners[first + i], box[0], box[1], cos[0, i], sin[0, i], cos[1, i], sin[1, i],
                      box[3] / 2.0, box[4] / 2.0)  # fmt: skip
        o, f = divmod(pairs[i], slot.shape[1])
        slot[o, f] = first + i + 1


MAKE_ALL_ROWS = 64  # fewer rows search again in microseconds: there the lazy store makes only what they read
NOT_COMPUTED, REQUESTED = 0, -1  # `LazyObjects.slot` of a pair not computed / requested by a search
# The searches' helpers that run per object or per pair are inlined where they are called (`inline="always"`):
# a compiled call that hands over arrays passes their structs and counts their references, which was 10-25 %
# of a search's time.


@njit(cache=True, inline="always")
def _request(slot, requests, o: int, f: int) -> None:
    """A search reached pair (o, f) without corners: list it once in ``requests`` (count at index 0, then
    the flat pair indices ``o * F + f``), marking it `REQUESTED` in ``slot``."""
    if slot[o, f] == NOT_COMPUTED:
        slot[o, f] = REQUESTED
        requests[0] += 1
        requests[requests[0]] = o * slot.shape[1] + f


@njit(cache=True, inline="always")
def _object_row(objects, rows, o: int) -> int:
    """The row of object o's centres and radii in the store ``objects`` (`LazyObjects.arrays`), whose
    ``rows`` the search holds, made here from its scene's boxes where it is not yet. Only a miss unpacks
    the store: taking its arrays out of the tuple costs reference counting at every call, which was a
    fifth of a search over thousands of rows."""
    if rows[o] >= 0:
        return rows[o]
    row, made, centres, radius, usable, boxes, object_start = objects[3:]
    s = _scene_of(object_start, o)
    frame_boxes = _scene_boxes(boxes, s)
    return _make_row(frame_boxes, usable[o], o - object_start[s], o, row, made, centres, radius)


@njit(cache=True)
def _search_arrays(objects):
    """What a search reads of the store ``objects`` (`LazyObjects.arrays`): ``corners, slot, requests``
    (of pairs), the objects' ``rows`` (through `_object_row`), the rows' ``centres, radius`` and ``usable
    (O, F)``."""
    return objects[0], objects[1], objects[2], objects[3], objects[5], objects[6], objects[7]


@njit(cache=True, inline="always")
def _make_row(frame_boxes, usable, n: int, o: int, row, made, centres, radius) -> int:
    """The next row (``made[0]``, then counted) of ``centres (B, F, 2)`` and ``radius (B, F)`` (half the
    diagonal; libm's hypot, which numpy's calls too), returned and set as store object o's ``row``, from
    object n of a scene's boxes ``(F, N, >=5)``, at the frames where it is ``usable (F,)`` (the searches
    read no other). hypot is most of the work, and an object's size rarely changes: it is taken again only
    where it does."""
    b = made[0]
    length = width = half_diagonal = np.nan
    for f in range(frame_boxes.shape[0]):
        if not usable[f]:
            continue
        centres[b, f, 0], centres[b, f, 1] = frame_boxes[f, n, 0], frame_boxes[f, n, 1]
        if frame_boxes[f, n, 3] != length or frame_boxes[f, n, 4] != width:
            length, width = frame_boxes[f, n, 3], frame_boxes[f, n, 4]
            half_diagonal = math.hypot(length, width) / 2.0
        radius[b, f] = half_diagonal
    row[o] = b
    made[0] = b + 1
    return b


@njit(cache=True)
def _make_rows(objects, store) -> None:
    """`_object_row` of each of ``objects`` (store objects) of the store ``store`` (`LazyObjects.arrays`),
    in the order given."""
    rows = store[3]
    for o in objects:
        _object_row(store, rows, o)


class LazyObjects:
    """What the searches read of the boxes of one or more scenes, each given frame-major ``(F, N_s,
    >=5)`` (x, y, heading, length, width per frame and object: its observations as they are, none copied
    or joined), its objects numbered after the previous scenes' (O in all), with ``usable (O, F)``, the
    frames where the metrics see each. A scene's scoring reads the few objects near the ego paths, not
    all O, and of those the few (object, frame) pairs near them, so each part is made where a search
    first reads it, and kept: a scene scored again makes only what it had not read.

    Per object: its centres ``(F, 2)`` and bounding-circle radii ``(F,)`` (at its usable frames),
    object-major rows of ``centres (O, F, 2)`` and ``radius (O, F)``, made in the order reached (``made
    (1,)`` of them, compact, so the pages written are few) at ``row (O,)`` (< 0 where not made). A batch
    of 60 scenes has ~5,000 objects: all their rows made up front was a fifth of its scoring time and most
    of a first scoring's object cost. A search makes a row itself, from its scene's boxes (``boxes``: each
    scene's array by address and shape, so that one compiled call reads any scene's without joining them;
    before, a batch's searches listed the rows they missed, and Python made them scene by scene between
    two runs of the search).

    Per pair: its corners, bit for bit what `corners_of_boxes` gives for all of them (numpy's trig rounds
    element by element, whatever the array around it; the arithmetic is per box). ``corners (M, 4, 2)``
    holds those computed in the order computed (rows beyond them spare capacity) and ``slot (O, F)`` says
    where each pair's are: its row + 1, `NOT_COMPUTED` (0) where they are not (zeros, so that the store's
    pages are touched only where written: a batch's slots are a megabyte, which filling with -1 wrote
    whole, a page fault per 4 kB) and `REQUESTED` where a search asked for them. The trig is most of a
    box's cost, and a full ``(O, F, 4, 2)`` store would be 30 MB read at scattered places, its boxes
    joined into one array first (13 MB copied)."""

    def __init__(self, scene_boxes: list[np.ndarray], usable: np.ndarray, capacity: int = 256):
        # the arrays the compiled searches read by address (`_scene_boxes`): held here, so they stay alive
        self.scene_boxes = [
            boxes
            if boxes.dtype == np.float64 and boxes.flags.c_contiguous
            else np.ascontiguousarray(boxes, float)
            for boxes in scene_boxes
        ]
        self.usable = usable
        num_objects, num_frames = usable.shape
        # plain Python over the few scenes: each numpy call here costs microseconds after a collection
        starts = [0]
        for boxes in self.scene_boxes:
            if boxes.ndim != 3 or boxes.shape[0] != num_frames or boxes.shape[2] < 5:
                raise ValueError(f"LazyObjects: boxes {boxes.shape} are not (F={num_frames}, N, >=5)")
            starts.append(starts[-1] + boxes.shape[1])
        if len(starts) == 1 or starts[-1] != num_objects:
            raise ValueError(
                f"LazyObjects: {starts[-1]} objects in {len(starts) - 1} scenes, {num_objects} usable"
            )
        self.boxes = np.array([(_address(boxes), *boxes.shape) for boxes in self.scene_boxes], dtype=np.int64)
        self.object_start = np.array(starts)
        self.row = np.full(num_objects, -1, dtype=np.int32)  # -1: not made
        self.made = np.zeros(1, dtype=np.int64)
        # room for every object's rows: only the rows made are ever written, so only their pages are touched
        self.centres = np.empty((num_objects, num_frames, 2))
        self.radius = np.empty((num_objects, num_frames))
        self.slot = np.zeros((num_objects, num_frames), dtype=np.int32)  # NOT_COMPUTED
        self.corners = np.empty((capacity, 4, 2))
        self.num_computed = 0
        # the searches' list of pairs they reached without corners (count first, at most one request
        # each): only the pages written are ever touched
        self._requests = np.empty(self.slot.size + 1, dtype=np.int64)

    @property
    def computed(self) -> np.ndarray:
        """``(O, F)`` whether each pair's corners are computed."""
        return self.slot > NOT_COMPUTED

    def rows_of(self, objects: np.ndarray) -> np.ndarray:
        """The rows ``(...)`` of ``objects`` (an index array), made where they are not."""
        objects = np.asarray(objects)
        todo = self.row[objects] < 0
        if todo.any():
            _make_rows(np.unique(objects[todo]), self.arrays())
        return self.row[objects]

    def make_all(self) -> None:
        """Make every object's row and the corners of every usable pair not made yet."""
        self.rows_of(np.arange(len(self.row)))
        self.compute(*np.nonzero(self.usable))

    def compute(self, objects: np.ndarray, frames: np.ndarray) -> None:
        """Compute the corners of the pairs ``(objects, frames)`` (index arrays of one shape) not computed
        yet."""
        objects, frames = np.ravel(objects), np.ravel(frames)
        todo = self.slot[objects, frames] <= NOT_COMPUTED
        if todo.any():
            self._compute_flat(np.unique(objects[todo] * self.slot.shape[1] + frames[todo]))

    def _compute_flat(self, pairs: np.ndarray) -> None:
        """Compute the corners of ``pairs`` (distinct flat indices ``o * F + f`` of pairs not computed, in
        ascending order): their boxes picked from their scenes' arrays, numpy's trig on their headings,
        then `box_corners`' arithmetic box by box (a few calls, as a search needs a few hundred pairs)."""
        picked, angles = np.empty((len(pairs), 5)), np.empty((2, len(pairs)))
        _pick_pairs(self.boxes, self.object_start, pairs, picked, angles)
        first, end = self.num_computed, self.num_computed + len(pairs)
        if end > len(self.corners):
            grown = np.empty((max(end, 2 * len(self.corners)), 4, 2))
            grown[:first] = self.corners[:first]
            self.corners = grown
        _store_corners(picked, np.cos(angles), np.sin(angles), self.corners, first, self.slot, pairs)
        self.num_computed = end

    def at(self, objects: np.ndarray, frames: np.ndarray) -> np.ndarray:
        """``(..., 4, 2)`` the corners of the pairs ``(objects, frames)`` (index arrays of one shape)."""
        self.compute(objects, frames)
        return self.corners[self.slot[objects, frames] - 1]

    def centroids_at(self, objects: np.ndarray, frames: np.ndarray) -> np.ndarray:
        """``(..., 2)`` GEOS centroids (`polygon_centroid`) of the boxes of the pairs ``(objects, frames)``."""
        return polygon_centroid(self.at(objects, frames))

    def arrays(self) -> tuple:
        """What a search takes of the store, as one tuple: ``(corners, slot, requests, row, made, centres,
        radius, usable, boxes, object_start)``, the last two what it makes rows from (`_object_row`)."""
        return (self.corners, self.slot, self._requests, self.row, self.made, self.centres, self.radius,
                self.usable, self.boxes, self.object_start)  # fmt: skip

    def read_by(self, kernel, num_rows: int = 1):
        """``kernel(arrays)`` of the store's `arrays`: a search that reads an object's rows through
        `_object_row` (which makes them) and the corners of a pair only where its ``slot`` is > 0, listing
        each pair it reached without them in ``requests`` (`_request`) (`first_box_contacts`,
        `nearest_boxes`, which search again only what they left unknown): run until it requests none,
        computing what it requested in between (twice at most where it requests all it could read after a
        miss, as those do).

        A search of ``num_rows`` ego rows, at least `MAKE_ALL_ROWS` and as many as the store's objects (a
        vocabulary of plans in one scene), reaches nearly every object, and each miss costs a second search
        of every row that met it: there every row and every usable pair's corners are made first
        (`make_all`), and it runs once (8,192 plans in a nuScenes scene of 181 objects: 9,000 pairs, about a
        millisecond, against tens for the second searches)."""
        if num_rows >= max(len(self.row), MAKE_ALL_ROWS):
            self.make_all()
        requests = self._requests
        while True:
            requests[0] = 0
            try:
                result = kernel(self.arrays())
                if requests[0] == 0:
                    return result
                self._compute_flat(np.sort(requests[1 : requests[0] + 1]))
            except BaseException:  # a request left marked would never be made again
                pairs = requests[1 : requests[0] + 1]
                self.slot.flat[pairs[self.slot.flat[pairs] == REQUESTED]] = NOT_COMPUTED
                raise


def ego_coords(poses: np.ndarray, vehicle) -> np.ndarray:
    """Ego footprint ``(..., 5, 2)``: FL, RL, RR, FR and the box centre, from rear-axle poses ``(..., >=3)``.

    numpy's trig on the headings and the lateral angles (heading + pi / 2, as `box_corners` takes it),
    then `box_corners`' arithmetic pose by pose in one compiled pass (the vectorised form was a dozen
    array operations on a few dozen poses)."""
    poses = np.asarray(poses, dtype=np.float64)
    flat = poses.reshape(-1, poses.shape[-1])
    angles = np.stack([flat[:, 2], flat[:, 2] + _HALF_PI])
    coords = np.empty((len(flat), 5, 2), dtype=np.float64)
    _ego_coords_from_trig(flat, np.cos(angles), np.sin(angles), vehicle.rear_axle_to_center,
                          vehicle.half_length, vehicle.half_width, coords)  # fmt: skip
    return coords.reshape(*poses.shape[:-1], 5, 2)


@njit(cache=True)
def _ego_coords_from_trig(poses, cos, sin, rear_axle_to_center, half_length, half_width, out):
    """`ego_coords` of ``poses (N, >=3)`` into ``out (N, 5, 2)``, given numpy's ``cos`` and ``sin`` ``(2,
    N)`` of the headings (row 0) and the lateral angles (row 1): the centre is the rear axle moved along
    the heading, then the corners around it."""
    for i in range(len(poses)):
        out[i, CENTER, 0] = poses[i, 0] + rear_axle_to_center * cos[0, i]
        out[i, CENTER, 1] = poses[i, 1] + rear_axle_to_center * sin[0, i]
        _corners_into(out[i], out[i, CENTER, 0], out[i, CENTER, 1], cos[0, i], sin[0, i], cos[1, i], sin[1, i],
                      half_length, half_width)  # fmt: skip


def _project(polygon: np.ndarray, axes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Min and max of the projections of ``polygon (..., V, 2)`` on ``axes (..., A, 2)`` -> ``(..., A)``."""
    projections = np.einsum("...vk,...ak->...av", polygon, axes)
    return projections.min(axis=-1), projections.max(axis=-1)


def _edge_normals(polygon: np.ndarray) -> np.ndarray:
    edges = np.roll(polygon, -1, axis=-2) - polygon
    return np.stack([-edges[..., 1], edges[..., 0]], axis=-1)


def convex_overlap(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Whether convex polygons ``a (..., V, 2)`` and ``b (..., W, 2)`` share a point (touching counts, like
    shapely's ``intersects``), by separating axes; the leading axes broadcast."""
    lead = np.broadcast_shapes(a.shape[:-2], b.shape[:-2])
    a = np.broadcast_to(a, lead + a.shape[-2:])
    b = np.broadcast_to(b, lead + b.shape[-2:])
    axes = np.concatenate([_edge_normals(a), _edge_normals(b)], axis=-2)
    a_min, a_max = _project(a, axes)
    b_min, b_max = _project(b, axes)
    separated = (a_max < b_min) | (b_max < a_min)
    return ~separated.any(axis=-1)


def rectangles_overlap(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """`convex_overlap` for rectangles ``(..., 4, 2)``: opposite edges are parallel, so the normals of two
    adjacent edges per rectangle are all the separating axes there are (half the projections); compiled,
    with each projection rounded as the einsum of `convex_overlap` rounds it (x * axis_x + y * axis_y)."""
    lead = np.broadcast_shapes(a.shape[:-2], b.shape[:-2])
    a, b = (_flat(np.asarray(x, dtype=np.float64), lead, 2) for x in (a, b))
    if a.flags.writeable != b.flags.writeable:  # the kernel loops over (a[i], b[i]): one array type
        a, b = (x if x.flags.writeable else x.copy() for x in (a, b))
    return _rectangles_overlap(a, b).reshape(lead)


@njit(cache=True, inline="always")
def _projection_separates(a, b, axis_x, axis_y) -> bool:
    a_min = a_max = a[0, 0] * axis_x + a[0, 1] * axis_y
    b_min = b_max = b[0, 0] * axis_x + b[0, 1] * axis_y
    for v in range(1, 4):
        projection = a[v, 0] * axis_x + a[v, 1] * axis_y
        a_min, a_max = min(a_min, projection), max(a_max, projection)
        projection = b[v, 0] * axis_x + b[v, 1] * axis_y
        b_min, b_max = min(b_min, projection), max(b_max, projection)
    return a_max < b_min or b_max < a_min


@njit(cache=True, inline="always")
def _rectangle_pair_overlaps(a: np.ndarray, b: np.ndarray) -> bool:
    """Separating axes of two rectangles ``(4, 2)``: the normals (-dy, dx) of edges 0 -> 1 and 1 -> 2 of
    each, until one separates them (the vectorised form checks all four; the answer is the same)."""
    for rectangle in (a, b):
        for e in range(2):
            dx = rectangle[e + 1, 0] - rectangle[e, 0]
            dy = rectangle[e + 1, 1] - rectangle[e, 1]
            if _projection_separates(a, b, -dy, dx):
                return False
    return True


@njit(cache=True)
def _rectangles_overlap(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    out = np.empty(len(a), dtype=np.bool_)
    for i in range(len(a)):
        out[i] = _rectangle_pair_overlaps(a[i], b[i])
    return out


@njit(cache=True)
def contact_extents(centres, radius, usable, ego_radius, num_steps, frame_offsets):
    """``(O, C, D, 4)`` the object side of `first_box_contacts`, which depends on the scene only (so a scene
    scored again reuses it): per object, chunk of `CONTACT_CHUNK` of ``num_steps`` ego steps and frame
    offset d, the box (min x, min y, max x, max y) of its usable centres in the frames the chunk's events
    of offset d read (``t + frame_offsets[d]``), grown by its radius, ``ego_radius`` and a margin wider than
    the circle test's. Objects object-major, ``centres (O, F, 2)``, ``radius (O, F)`` and ``usable (O,
    F)``; `first_box_contacts` computes only those of the objects a row may reach
    (`object_contact_extent`), this all of them."""
    num_chunks = (num_steps + CONTACT_CHUNK - 1) // CONTACT_CHUNK
    extent = np.empty((len(usable), num_chunks, len(frame_offsets), 4))
    for o in range(len(usable)):
        object_contact_extent(
            centres[o], radius[o], usable[o], ego_radius, num_steps, frame_offsets, extent[o]
        )
    return extent


@njit(cache=True, inline="always")
def object_contact_extent(centres, radius, usable, ego_radius, num_steps, frame_offsets, out):
    """`contact_extents` of one object, into ``out (C, D, 4)``, from its ``centres (F, 2)``, ``radius
    (F,)`` and ``usable (F,)``: each usable frame f grows, per offset d, the chunk of the step that reads it
    (t = f - ``frame_offsets[d]``, if 0 <= t < ``num_steps``)."""
    out[:, :, :2], out[:, :, 2:] = np.inf, -np.inf
    for f in range(len(usable)):
        if not usable[f]:
            continue
        reach = radius[f] + ego_radius + 1e-3
        low_x, low_y = centres[f, 0] - reach, centres[f, 1] - reach
        high_x, high_y = centres[f, 0] + reach, centres[f, 1] + reach
        for d in range(len(frame_offsets)):
            t = f - frame_offsets[d]
            if 0 <= t < num_steps:
                box = out[t // CONTACT_CHUNK, d]
                box[0], box[1] = min(box[0], low_x), min(box[1], low_y)
                box[2], box[3] = max(box[2], high_x), max(box[3], high_y)


@njit(cache=True)
def first_box_contacts(
    ego_coords, velocity, offsets_s, frame_offsets, active, ego_radius,
    objects, whole_extents, object_start, group, extent, extent_known, out,
):  # fmt: skip
    """``out (R, max_objects)``, returned: for each row and object n of its scene, the first event ``t * D
    + d`` (-1: none, and beyond the scene's objects) at which the ego box of step t, moved by ``velocity[r,
    t] * offsets_s[d]``, touches the object's box of frame ``t + frame_offsets[d]``, visiting events in (t,
    d) order and only steps where ``active[r, t]``; searched where ``out`` holds -2, kept elsewhere.

    Ego: corners FL, RL, RR, FR and centre ``ego_coords (R, >=T, 5, 2)`` (`ego_coords`, read as they are:
    no corners or centres gathered into arrays of their own), velocity ``(R, T, 2)``, bounding-circle
    radius ``ego_radius``. Objects, all scenes' numbered in one sequence (O in all; scene g holds objects
    ``object_start[g]:object_start[g + 1]`` and row r is in scene ``group[r]``), in the store ``objects``
    (`LazyObjects.arrays`): object o's centres, bounding-circle radii and usable frames at its row
    (`_object_row`), pair (o, f)'s corners at ``corners[slot[o, f] - 1]``, read only where ``slot (O,
    F)`` is > 0; ``whole_extents (O, 5)``: their `centre_extents`; ``extent (O, C, D, 4)``: their `contact_extents`
    for these T steps, frame offsets and ego radius where ``extent_known (O,)``, the others computed here
    where a row needs them (and marked). A pair without corners (requested, `_request`, with every pair it
    could read after it for that object) leaves the result -2 (unknown; `LazyObjects` computes those and
    runs the search again for them). A pair is a contact when the
    bounding circles meet (1e-6 m margin) and the rectangles share a point (`rectangles_overlap`); the
    moved box is ``corner + velocity * offset``, rounded as the vectorised form rounds it. An object whose
    centres' box over all frames, grown as the extents are, is apart from the box of all the row's moved
    centres is skipped whole (most of a crop's objects: their rows and chunk extents are never made), and
    per chunk of `CONTACT_CHUNK` steps and offset, the events whose swept extents are apart (per offset:
    the ego projected 0.9 s ahead is metres from where it is at 0.3 s, so one box over all offsets met
    several times as many objects). Both boxes only grow what the circle test accepts (rounding is
    monotone), so neither skips a contact. NC is the case D = 1 with no offset; TTC projects the ego
    straight ahead by 0, 0.3, 0.6 and 0.9 s."""
    corners, slot, requests, rows, centres, radius, usable = _search_arrays(objects)
    num_rows, num_steps = active.shape
    num_offsets = len(offsets_s)
    num_chunks = (num_steps + CONTACT_CHUNK - 1) // CONTACT_CHUNK
    moved = np.empty((4, 2))
    swept = np.empty((num_chunks, num_offsets, 4))  # per chunk and offset: the box of the row's moved centres
    swept_all = np.empty(4)  # theirs over all chunks and offsets
    for r in range(num_rows):
        g = group[r]
        num_objects = object_start[g + 1] - object_start[g]
        out[r, num_objects:] = -1
        if not (out[r, :num_objects] == -2).any():
            continue
        swept[:, :, :2], swept[:, :, 2:] = np.inf, -np.inf
        for t in range(num_steps):
            if active[r, t]:
                c = t // CONTACT_CHUNK
                for d in range(num_offsets):
                    x = ego_coords[r, t, CENTER, 0] + velocity[r, t, 0] * offsets_s[d]
                    y = ego_coords[r, t, CENTER, 1] + velocity[r, t, 1] * offsets_s[d]
                    swept[c, d, 0], swept[c, d, 2] = min(swept[c, d, 0], x), max(swept[c, d, 2], x)
                    swept[c, d, 1], swept[c, d, 3] = min(swept[c, d, 1], y), max(swept[c, d, 3], y)
        swept_all[0], swept_all[1] = swept[:, :, 0].min(), swept[:, :, 1].min()
        swept_all[2], swept_all[3] = swept[:, :, 2].max(), swept[:, :, 3].max()
        for n in range(num_objects):
            if out[r, n] != -2:
                continue
            o = object_start[g] + n
            # elements, not row views: a view counts references, and this runs for every row and object
            reach = whole_extents[o, 4] + ego_radius + 1e-3
            if (
                swept_all[2] < whole_extents[o, 0] - reach
                or whole_extents[o, 2] + reach < swept_all[0]
                or swept_all[3] < whole_extents[o, 1] - reach
                or whole_extents[o, 3] + reach < swept_all[1]
            ):
                out[r, n] = -1
                continue
            b = _object_row(objects, rows, o)
            if not extent_known[o]:
                object_contact_extent(centres[b], radius[b], usable[o], ego_radius, num_steps, frame_offsets,
                                      extent[o])  # fmt: skip
                extent_known[o] = True
            found, unknown = -1, False
            for c in range(num_chunks):
                near = 0  # bit d: the chunk's boxes of offset d meet
                for d in range(num_offsets):
                    if not (
                        swept[c, d, 2] < extent[o, c, d, 0]
                        or extent[o, c, d, 2] < swept[c, d, 0]
                        or swept[c, d, 3] < extent[o, c, d, 1]
                        or extent[o, c, d, 3] < swept[c, d, 1]
                    ):
                        near |= 1 << d
                if near == 0:
                    continue
                for t in range(c * CONTACT_CHUNK, min((c + 1) * CONTACT_CHUNK, num_steps)):
                    if not active[r, t]:
                        continue
                    for d in range(num_offsets):
                        f = t + frame_offsets[d]
                        if not (near >> d) & 1 or not usable[o, f]:
                            continue
                        vx, vy = velocity[r, t, 0] * offsets_s[d], velocity[r, t, 1] * offsets_s[d]
                        dx = ego_coords[r, t, CENTER, 0] + vx - centres[b, f, 0]
                        dy = ego_coords[r, t, CENTER, 1] + vy - centres[b, f, 1]
                        reach = ego_radius + radius[b, f] + 1e-6
                        if dx * dx + dy * dy > reach * reach:
                            continue
                        if slot[o, f] <= NOT_COMPUTED:
                            _request(slot, requests, o, f)
                            unknown = True
                            continue
                        if unknown:
                            continue
                        for v in range(4):
                            moved[v, 0] = ego_coords[r, t, v, 0] + vx
                            moved[v, 1] = ego_coords[r, t, v, 1] + vy
                        if _rectangle_pair_overlaps(moved, corners[slot[o, f] - 1]):
                            found = t * num_offsets + d
                            break
                    if found >= 0:
                        break
                if found >= 0:
                    break
            out[r, n] = -2 if unknown else found
    return out


def segment_overlaps_convex(p0: np.ndarray, p1: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """Whether segments ``p0 -> p1`` ``(..., 2)`` touch convex polygons ``(..., V, 2)`` (finite coordinates):
    no separating axis among the segment's normal and direction and the polygon's edge normals."""
    p0, p1, polygon = (np.asarray(a, dtype=np.float64) for a in (p0, p1, polygon))
    shape = np.broadcast_shapes(p0.shape[:-1], p1.shape[:-1], polygon.shape[:-2])
    out = np.empty(shape, dtype=bool)
    _segments_touch_convex(
        _flat(p0, shape, 1), _flat(p1, shape, 1), _flat(polygon, shape, 2), out.reshape(-1)
    )
    return out


def _flat(array: np.ndarray, shape: tuple, tail_ndim: int) -> np.ndarray:
    """``array`` (leading axes, then ``tail_ndim`` axes) broadcast to ``(*shape, *tail)`` and seen as
    ``(prod(shape), *tail)``: a view where its leading axes are ``shape`` already (broadcasting costs
    several microseconds a call)."""
    tail = array.shape[array.ndim - tail_ndim :]
    if array.shape[: array.ndim - tail_ndim] != shape:
        array = np.broadcast_to(array, (*shape, *tail))
    return array.reshape(-1, *tail)


@njit(cache=True)
def _segments_touch_convex(p0, p1, polygons, out):
    """`segment_overlaps_convex` of ``p0, p1 (M, 2)`` and ``polygons (M, V, 2)`` into ``out (M,)``; each
    projection is ``x * axis_x + y * axis_y``, as numpy's ``einsum`` over the two coordinates rounds it."""
    num_vertices = polygons.shape[1]
    for m in range(len(out)):
        x0, y0, x1, y1 = p0[m, 0], p0[m, 1], p1[m, 0], p1[m, 1]
        dx, dy = x1 - x0, y1 - y0
        touching = True
        for a in range(num_vertices + 2):
            if a == 0:
                axis_x, axis_y = -dy, dx
            elif a == 1:
                axis_x, axis_y = dx, dy
            else:
                e, following = a - 2, (a - 1) % num_vertices
                axis_x = -(polygons[m, following, 1] - polygons[m, e, 1])
                axis_y = polygons[m, following, 0] - polygons[m, e, 0]
            s0, s1 = x0 * axis_x + y0 * axis_y, x1 * axis_x + y1 * axis_y
            low = high = polygons[m, 0, 0] * axis_x + polygons[m, 0, 1] * axis_y
            for v in range(1, num_vertices):
                g = polygons[m, v, 0] * axis_x + polygons[m, v, 1] * axis_y
                low, high = min(low, g), max(high, g)
            if max(s0, s1) < low or high < min(s0, s1):
                touching = False
                break
        out[m] = touching


def polygon_centroid(polygon: np.ndarray) -> np.ndarray:
    """Centroids ``(..., 2)`` of simple polygons ``(..., V, 2)`` with GEOS' arithmetic (triangle fan from the
    first vertex, ``sum(area2 * (p0 + pi + pi+1)) / 3 / sum(area2)``), which shapely's ``centroid`` uses;
    the relative-angle tests of NC and TTC are sensitive to its last bit."""
    polygon = np.asarray(polygon, dtype=np.float64)
    out = np.empty((*polygon.shape[:-2], 2))
    _centroids(np.ascontiguousarray(polygon).reshape(-1, *polygon.shape[-2:]), out.reshape(-1, 2))
    return out


@njit(cache=True, error_model="numpy")
def _centroids(polygons, out):
    """`polygon_centroid` of ``polygons (M, V, 2)`` into ``out (M, 2)``, one polygon at a time (the float64
    operations of the triangle fan in GEOS' order; NaN or inf for a degenerate polygon, no error)."""
    for m in range(len(polygons)):
        base_x, base_y = polygons[m, 0, 0], polygons[m, 0, 1]
        cg_x = cg_y = area = 0.0
        for i in range(1, polygons.shape[1] - 1):
            p1_x, p1_y, p2_x, p2_y = (
                polygons[m, i, 0],
                polygons[m, i, 1],
                polygons[m, i + 1, 0],
                polygons[m, i + 1, 1],
            )
            area2 = (p1_x - base_x) * (p2_y - base_y) - (p2_x - base_x) * (p1_y - base_y)
            cg_x = cg_x + area2 * (base_x + p1_x + p2_x)
            cg_y = cg_y + area2 * (base_y + p1_y + p2_y)
            area = area + area2
        out[m, 0] = cg_x / 3 / area
        out[m, 1] = cg_y / 3 / area


def _orientation(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Sign of the turn a -> b -> c: 1 counter-clockwise, -1 clockwise, 0 collinear."""
    return np.sign(
        (b[..., 0] - a[..., 0]) * (c[..., 1] - a[..., 1]) - (b[..., 1] - a[..., 1]) * (c[..., 0] - a[..., 0])
    )


def _on_segment(a: np.ndarray, b: np.ndarray, p: np.ndarray) -> np.ndarray:
    """Whether collinear point p lies within the bounding box of segment a-b."""
    return (
        (np.minimum(a[..., 0], b[..., 0]) <= p[..., 0])
        & (p[..., 0] <= np.maximum(a[..., 0], b[..., 0]))
        & (np.minimum(a[..., 1], b[..., 1]) <= p[..., 1])
        & (p[..., 1] <= np.maximum(a[..., 1], b[..., 1]))
    )


def segments_intersect(p1: np.ndarray, p2: np.ndarray, q1: np.ndarray, q2: np.ndarray) -> np.ndarray:
    """Whether segments p1-p2 and q1-q2 ``(..., 2)`` share a point (touching and collinear overlap count)."""
    d1, d2 = _orientation(q1, q2, p1), _orientation(q1, q2, p2)
    d3, d4 = _orientation(p1, p2, q1), _orientation(p1, p2, q2)
    proper = (d1 * d2 < 0) & (d3 * d4 < 0)
    touching = (
        ((d1 == 0) & _on_segment(q1, q2, p1))
        | ((d2 == 0) & _on_segment(q1, q2, p2))
        | ((d3 == 0) & _on_segment(p1, p2, q1))
        | ((d4 == 0) & _on_segment(p1, p2, q2))
    )
    return proper | touching


def boxes_touch_polygon(
    boxes: np.ndarray, polygon_edges: np.ndarray, corner_inside: np.ndarray
) -> np.ndarray:
    """shapely ``intersects`` of boxes ``(B, 4, 2)`` with one polygon given by its ring edges ``(E, 2, 2)``,
    knowing which boxes have a corner strictly inside it ``(B,)``: otherwise they touch only if an edge of
    the box meets an edge of the polygon, or the polygon lies wholly inside the box (its first vertex)."""
    box_edges_start, box_edges_end = boxes, np.roll(boxes, -1, axis=-2)  # (B, 4, 2)
    crossing = segments_intersect(
        box_edges_start[:, :, None],
        box_edges_end[:, :, None],
        polygon_edges[None, None, :, 0],
        polygon_edges[None, None, :, 1],
    ).any(axis=(1, 2))
    vertex = polygon_edges[0, 0]
    inside = np.all(
        _orientation(box_edges_start, box_edges_end, np.broadcast_to(vertex, box_edges_start.shape)) > 0,
        axis=1,
    )
    return corner_inside | crossing | inside


def corners_of_boxes(boxes: np.ndarray) -> np.ndarray:
    """Corners ``(..., 4, 2)`` (FL, RL, RR, FR) of boxes ``(..., 5)`` = (x, y, heading, length, width)."""
    boxes = np.asarray(boxes, dtype=np.float64)
    return box_corners(boxes[..., :2], boxes[..., 2], boxes[..., 3] / 2.0, boxes[..., 4] / 2.0)


_NEXT_CORNER = np.array([1, 2, 3, 0])


def convex_distance(corners_a: np.ndarray, corners_b: np.ndarray) -> np.ndarray:
    """Distance between convex quadrilaterals ``(..., 4, 2)`` (broadcast); 0 where they intersect."""
    a, b = np.broadcast_arrays(corners_a, corners_b)

    def corner_to_edges(points, poly):
        start = poly[..., None, :, :]
        edge = poly[..., _NEXT_CORNER, :][..., None, :, :] - start
        rel = points[..., :, None, :] - start
        t = np.clip((rel * edge).sum(-1) / np.maximum((edge * edge).sum(-1), 1e-12), 0.0, 1.0)
        return np.linalg.norm(rel - t[..., None] * edge, axis=-1).min(axis=(-1, -2))

    dist = np.minimum(corner_to_edges(a, b), corner_to_edges(b, a))
    return np.where(convex_overlap(a, b), 0.0, dist)


@njit(cache=True)
def _point_to_segment_squared(px: float, py: float, ax: float, ay: float, bx: float, by: float) -> float:
    ex, ey = bx - ax, by - ay
    rx, ry = px - ax, py - ay
    t = min(max((rx * ex + ry * ey) / max(ex * ex + ey * ey, 1e-12), 0.0), 1.0)
    dx, dy = rx - t * ex, ry - t * ey
    return dx * dx + dy * dy


@njit(cache=True)
def _edges_separate(polygon, a, b, num_edges: int) -> bool:
    """Whether the normal (-dy, dx) of one of the edges 0 -> 1 .. ``num_edges - 1`` -> ``num_edges`` (mod 4)
    of quadrilateral ``polygon`` separates a and b (a function, not a loop over (a, b) as in
    `_rectangles_overlap`: here a and b may differ in array type)."""
    for e in range(num_edges):
        k = (e + 1) % 4
        dx = polygon[k, 0] - polygon[e, 0]
        dy = polygon[k, 1] - polygon[e, 1]
        if _projection_separates(a, b, -dy, dx):
            return True
    return False


@njit(cache=True)
def rectangle_distance(a: np.ndarray, b: np.ndarray) -> float:
    """`convex_distance` of two rectangles ``(4, 2)``, compiled, for loops over many pairs: 0 where they
    touch, else the smallest corner-to-edge distance either way."""
    if not (
        _edges_separate(a, a, b, 2) or _edges_separate(b, a, b, 2)
    ):  # a rectangle's other normals are these
        return 0.0
    return _corner_edge_distance(a, b)


@njit(cache=True)
def _corner_edge_distance(a: np.ndarray, b: np.ndarray) -> float:
    """The smallest distance from a corner of either quadrilateral ``(4, 2)`` to an edge of the other: their
    distance where they do not touch."""
    best = np.inf
    for i in range(4):
        for j in range(4):
            k = (j + 1) % 4
            best = min(best, _point_to_segment_squared(a[i, 0], a[i, 1], b[j, 0], b[j, 1], b[k, 0], b[k, 1]))
            best = min(best, _point_to_segment_squared(b[i, 0], b[i, 1], a[j, 0], a[j, 1], a[k, 0], a[k, 1]))
    return np.sqrt(best)  # the root of the smallest square is the smallest root: sqrt rounds monotonically


@njit(cache=True)
def quads_overlap(a: np.ndarray, b: np.ndarray) -> bool:
    """`convex_overlap` of two quadrilaterals ``(4, 2)``, compiled: all eight edge normals, as there
    (`rectangles_overlap` tests four, which can round differently where boxes touch)."""
    return not (_edges_separate(a, a, b, 4) or _edges_separate(b, a, b, 4))


@njit(cache=True)
def quads_distance(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """`convex_distance` of every quadrilateral of ``a (R, 4, 2)`` to every one of ``b (M, 4, 2)`` -> ``(R, M)``,
    compiled and bit for bit the same (C-contiguous float64 inputs)."""
    out = np.empty((len(a), len(b)))
    for r in range(len(a)):
        for m in range(len(b)):
            out[r, m] = 0.0 if quads_overlap(a[r], b[m]) else _corner_edge_distance(a[r], b[m])
    return out


@njit(cache=True)
def _half_extent(box, ux: float, uy: float) -> float:
    """Half the width of rectangle ``box (4, 2)`` (FL, RL, RR, FR) projected on the unit vector u."""
    along = 0.5 * abs((box[0, 0] - box[1, 0]) * ux + (box[0, 1] - box[1, 1]) * uy)
    across = 0.5 * abs((box[0, 0] - box[3, 0]) * ux + (box[0, 1] - box[3, 1]) * uy)
    return along + across


@njit(cache=True)
def _separation_bound(ego, ex: float, ey: float, box, cx: float, cy: float) -> float:
    """A lower bound of the distance between two rectangles with centres e and c: their gap along the
    line of centres (a separating-axis projection, so never more than the distance); -inf if e == c."""
    apart = np.hypot(cx - ex, cy - ey)
    if apart == 0.0:
        return -np.inf
    ux, uy = (cx - ex) / apart, (cy - ey) / apart
    return apart - _half_extent(ego, ux, uy) - _half_extent(box, ux, uy)


_BOUND_SLACK = 1e-9  # rounding of the bound: a pair is skipped only when it is surely no closer
_REACH_SLACK = 1e-4  # m, rounding of corners and centres against the circumradii of the reach test


def centre_extents(centres: np.ndarray, radius: np.ndarray, usable: np.ndarray) -> np.ndarray:
    """``(O, 5)`` per object over its usable frames: the box of its centres (min x, min y, max x, max y) and
    its largest circumradius (inf, inf, -inf, -inf, 0 where it is never usable), for `nearest_boxes` and
    `first_box_contacts` (a pack takes them in one compiled pass over the boxes, `pack.object_summaries`)."""
    low = np.where(usable[..., None], centres, np.inf).min(axis=1, initial=np.inf)
    high = np.where(usable[..., None], centres, -np.inf).max(axis=1, initial=-np.inf)
    widest = np.where(usable, radius, 0.0).max(axis=1, initial=0.0)
    return np.concatenate([low, high, widest[:, None]], axis=1)


@njit(cache=True, inline="always")
def _closest_centres(ego_centres, centres, usable, num_steps: int) -> tuple[float, int]:
    """The smallest squared distance between ``ego_centres (T, 2)`` and one object's usable ``centres (F,
    2)`` at the same step, and its earliest step (inf, -1 where there is none)."""
    closest, first = np.inf, -1
    for t in range(num_steps):
        if usable[t]:
            dx, dy = centres[t, 0] - ego_centres[t, 0], centres[t, 1] - ego_centres[t, 1]
            if dx * dx + dy * dy < closest:
                closest, first = dx * dx + dy * dy, t
    return closest, first


@njit(cache=True)
def nearest_boxes(
    ego_corners, ego_centres, ego_radius, objects, extents, object_start, group, distance, step, nearest,
):  # fmt: skip
    """Closest approach of each row's ego box to the objects of its scene: ego boxes ``ego_corners (R, T,
    4, 2)`` with centres ``(R, T, 2)`` and circumradius ``ego_radius`` at step t against the usable objects
    of frame t of scene ``group[r]`` (all scenes' objects in the store ``objects`` as in
    `first_box_contacts`; their `centre_extents` ``(O, 5)``; scene g's are ``object_start[g]:object_start[g
    + 1]``). Into ``distance``, ``step`` and ``nearest`` ``(R,)``, for the rows whose step is -2 (the others
    are kept), returned: the distance (inf where there is no object), its step and object (the index in the
    scene; -1 there); of equal distances, the earliest step and then the lowest object. A row that reaches
    a pair whose corners are not computed requests it (`_request`) and every pair it could read after it,
    and keeps step -2 (unknown; see `LazyObjects`).

    Per row, the pair with the closest centres is measured first (found object by object, nearest centre
    box first, skipping each object whose box is farther than the closest centres so far); every other
    pair only where its centres are within the best distance so far plus both circumradii (a multiply-add
    per pair; per object first, from its closest centres and largest radius, which skips every far object
    at once) and its `_separation_bound` (exact for boxes side by side along the line of their centres)
    is below that distance, so a row costs a few squared centre distances per object and a few exact
    distances. A pair is skipped only where it is surely farther (in floating point too: rounding is
    monotone) than the best so far, so the order of the visits does not change the result."""
    corners, slot, requests, rows, centres, radius, usable = _search_arrays(objects)
    num_rows, num_steps = ego_centres.shape[0], ego_centres.shape[1]
    most = 0
    for g in range(len(object_start) - 1):
        most = max(most, object_start[g + 1] - object_start[g])
    # per object: a lower bound of its squared centre distances over the horizon (exact once visited)
    closest_by_object = np.empty(most)
    for r in range(num_rows):
        if step[r] != -2:
            continue
        base = object_start[group[r]]
        num_objects = object_start[group[r] + 1] - base
        low_x, low_y = ego_centres[r, :, 0].min(), ego_centres[r, :, 1].min()
        high_x, high_y = ego_centres[r, :, 0].max(), ego_centres[r, :, 1].max()
        start, start_bound = -1, np.inf
        for n in range(num_objects):
            gap_x = max(extents[base + n, 0] - high_x, low_x - extents[base + n, 2], 0.0)
            gap_y = max(extents[base + n, 1] - high_y, low_y - extents[base + n, 3], 0.0)
            closest_by_object[n] = gap_x * gap_x + gap_y * gap_y
            if closest_by_object[n] < start_bound:
                start, start_bound = n, closest_by_object[n]
        closest, first_t, first_n = np.inf, -1, -1
        for k in range(-1, num_objects if start >= 0 else -1):  # the nearest box first, then in order
            n = start if k < 0 else k
            if (k >= 0 and n == start) or closest_by_object[n] > closest:
                continue
            b = _object_row(objects, rows, base + n)
            squared, t = _closest_centres(ego_centres[r], centres[b], usable[base + n], num_steps)
            closest_by_object[n] = squared
            if squared < closest or (squared == closest and (t, n) < (first_t, first_n)):
                closest, first_t, first_n = squared, t, n
        if first_t < 0:
            distance[r], step[r], nearest[r] = np.inf, -1, -1
            continue
        unknown = slot[base + first_n, first_t] <= NOT_COMPUTED
        if unknown:  # its distance is at most that of the centres, which lie in the boxes
            _request(slot, requests, base + first_n, first_t)
            best = np.sqrt(closest) + _REACH_SLACK
        else:
            best = rectangle_distance(ego_corners[r, first_t], corners[slot[base + first_n, first_t] - 1])
        best_t, best_n = first_t, first_n
        for n in range(num_objects):
            reach = best + ego_radius + extents[base + n, 4] + _REACH_SLACK
            if closest_by_object[n] > reach * reach:  # so is every step's below
                continue
            b = _object_row(objects, rows, base + n)
            for t in range(num_steps):
                if not usable[base + n, t] or (t == first_t and n == first_n):
                    continue
                ex, ey = ego_centres[r, t, 0], ego_centres[r, t, 1]
                cx, cy = centres[b, t, 0], centres[b, t, 1]
                reach = best + ego_radius + radius[b, t] + _REACH_SLACK
                if (cx - ex) * (cx - ex) + (cy - ey) * (cy - ey) > reach * reach:
                    continue
                if slot[base + n, t] <= NOT_COMPUTED:
                    _request(slot, requests, base + n, t)
                    unknown = True
                    continue
                if unknown:
                    continue
                box = corners[slot[base + n, t] - 1]
                if _separation_bound(ego_corners[r, t], ex, ey, box, cx, cy) >= best + _BOUND_SLACK:
                    continue
                d = rectangle_distance(ego_corners[r, t], box)
                if d < best or (d == best and (t, n) < (best_t, best_n)):
                    best, best_t, best_n = d, t, n
        if not unknown:
            distance[r], step[r], nearest[r] = best, best_t, best_n
    return distance, step, nearest


def ego_box(pose: np.ndarray, v) -> np.ndarray:
    """The (x, y, heading, length, width) box ``(..., 5)`` of vehicle ``v`` (`VehicleParameters`) at
    rear-axle ``pose (..., 3)``."""
    pose = np.asarray(pose, dtype=np.float64)
    centre_x = pose[..., 0] + v.rear_axle_to_center * np.cos(pose[..., 2])
    centre_y = pose[..., 1] + v.rear_axle_to_center * np.sin(pose[..., 2])
    shape = np.broadcast_to(np.array([v.length, v.width]), (*pose.shape[:-1], 2))
    return np.concatenate([np.stack([centre_x, centre_y, pose[..., 2]], axis=-1), shape], axis=-1)
