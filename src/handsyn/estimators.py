"""What every handsyn estimator says about its input: one mixin for the scikit-learn tags of a shaped input and
for scikit-learn's input checks raised as :class:`~handsyn.errors.InputError`.

An estimator names the kind of input it takes in one class attribute, ``_input_kind``, and the tags follow
(``INPUT_KINDS``); ``_validate_shaped`` runs scikit-learn's ``validate_data`` (shape, NaN/inf, complex, sparse,
sample count, ``n_features_in_``) and turns its ``ValueError`` into one ``InputError`` that starts with what the
input is (``_input_name``, or ``what`` for one call).
"""
from __future__ import annotations

from typing import Any, ClassVar

from sklearn.utils.multiclass import check_classification_targets
from sklearn.utils.validation import validate_data

from handsyn.errors import InputError

__all__ = ["INPUT_KINDS", "ShapedInputMixin"]

# input kind -> (two_d_array, three_d_array), scikit-learn's input tags
INPUT_KINDS: dict[str, tuple[bool, bool]] = {
    "matrix": (True, False),      # (n_samples, n_features), any width: scikit-learn's default
    "rows": (False, False),       # (n_samples, width) whose width and layout the parameters fix
    "sequences": (False, False),  # a list of arrays, one per sequence or recording
    "array3d": (False, True),     # one (n, a, b) array, e.g. profiles (n_gestures, n_joints, T)
    "landmarks": (False, True),   # landmarks (n, 21, 2|3), or their flat rows (n, 42|63), no other matrix
}

_NO_Y = "no_validation"  # scikit-learn's marker for "no y given"


class ShapedInputMixin:
    """Tags from the input kind, and scikit-learn's input checks raised as :class:`InputError`.

    Put it first among the bases (before scikit-learn's mixins and ``BaseEstimator``). Class attributes:

    ``_input_kind``
        a key of :data:`INPUT_KINDS` (checked when the class is made).
    ``_input_name``
        how error messages name the input (``"LMNN"``, ``"X (postures, shape (n_samples, n_joints))"``, ...).
    ``_target_required``
        the estimator needs ``y`` (a transformer fitted on labels); classifiers need it anyway.
    ``_binary_only``
        a classifier of exactly two classes.
    ``_multi_output``
        a regressor whose target has one column per output (e.g. one per robot joint).
    """

    _input_kind: ClassVar[str] = "matrix"
    _input_name: ClassVar[str] = "X"
    _target_required: ClassVar[bool] = False
    _binary_only: ClassVar[bool] = False
    _multi_output: ClassVar[bool] = False

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if cls._input_kind not in INPUT_KINDS:
            raise TypeError(f"{cls.__name__}._input_kind: {cls._input_kind!r} is not one of "
                            f"{', '.join(INPUT_KINDS)}")

    def __sklearn_tags__(self) -> Any:
        tags = super().__sklearn_tags__()  # type: ignore[misc]
        tags.input_tags.two_d_array, tags.input_tags.three_d_array = INPUT_KINDS[self._input_kind]
        if self._target_required:
            tags.target_tags.required = True
        if self._binary_only:
            tags.classifier_tags.multi_class = False
        if self._multi_output:
            tags.target_tags.multi_output = True
        return tags

    def _input_hint(self, message: str, reset: bool) -> str:
        """Text added to a failed check's message (e.g. what the model was trained on); none by default."""
        return ""

    def _validate_shaped(self, X: Any, y: Any = _NO_Y, *, reset: bool = True, what: str | None = None,
                         classes: bool = False, **check_params: Any) -> Any:
        """scikit-learn's ``validate_data(self, X, y, reset=reset, **check_params)``: ``X`` (and ``y`` when
        given) checked and converted, ``n_features_in_`` set (``reset``) or compared.

        ``classes`` also checks ``y`` as class labels. A failed check raises :class:`InputError`
        ``"<what or _input_name>: <scikit-learn's message><_input_hint>"``.
        """
        try:
            out = validate_data(self, X, y, reset=reset, **check_params)
            if classes:
                check_classification_targets(out[1])
        except ValueError as exc:
            raise InputError(f"{what or self._input_name}: {exc}{self._input_hint(str(exc), reset)}") from None
        return out
