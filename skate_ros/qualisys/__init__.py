"""Qualisys QTM: the real-time protocol codec, a source through the vendor's ``qtm-rt`` client,
and a QTM RT server simulator. No rclpy here."""
from __future__ import annotations

from .client import QtmParams, QtmReceiver, QtmStats, frame_from_packet
from .server import QtmServer, QtmServerParams

__all__ = ['QtmParams', 'QtmReceiver', 'QtmServer', 'QtmServerParams', 'QtmStats',
           'frame_from_packet']
